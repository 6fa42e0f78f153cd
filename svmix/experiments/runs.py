"""Run folders: ``<runs_dir>/<scenario>/<algo>/seed<k>/``.

Contents: config.yaml (resolved config, scenario fields included), metrics.csv (one row per
test episode), train.csv (one row per training episode), tb/ (TensorBoard), checkpoints/
(latest.pt every --checkpoint-every episodes and at every evaluation, final.pt at the end;
each written to a uniquely named temporary file, fsynced and renamed; latest.pt is a hard
link to the newest of the kept ckpt-<episode>.pt files, see checkpoints.py), curve.png,
summary.json. While a command writes the folder it holds the lock on its .lock file
(run_lock.py).

A run trained by another library under svmix's protocol (its config.yaml names the library
in ``learner.library``, as ``benchmarks/sb3_protocol.py`` writes it) has no svmix checkpoint:
it is finished once its summary.json is written, which its runner does last.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["METRIC_COLUMNS", "TRAIN_COLUMNS", "DIAGNOSTICS", "run_dir", "folder_state",
           "is_finished", "external_library",
           "check_start", "RunFolder", "check_writable_dir", "save_checkpoint", "write_csv",
           "read_csv", "write_config", "read_config", "plot_curve"]

#: per test episode: U, Flow's metric (mean speed), U's two reward terms, the merge's
#: vehicles that left the network and those still waiting to enter at the end, and the kind
#: of collision that ended it (at the crossing / merge zone, rear-end)
METRIC_COLUMNS = ["episode", "test_index", "utility", "mean_speed", "collided", "length",
                  "speed_term", "headway_penalty", "exited", "waiting_end",
                  "conflict_collision", "rear_end_collision"]
#: learner diagnostics logged per update (means over the round's updates): approximate KL,
#: explained variance of the value path, std across agents of their mean action, gradient
#: norms before clipping (clip_fraction, approx_kl are in TRAIN_COLUMNS already)
DIAGNOSTICS = ("approx_kl", "explained_variance", "action_spread", "actor_grad_norm",
               "value_grad_norm")
TRAIN_COLUMNS = ["episode", "env_steps", "return", "utility", "mean_speed", "collided",
                 "length", "actor_loss", "value_loss", "clip_fraction", "approx_kl", "entropy",
                 "mean_std", "updates", "explained_variance", "action_spread",
                 "actor_grad_norm", "value_grad_norm"]


def run_dir(runs_dir: str | Path, scenario: str, algo: str, seed: int) -> Path:
    return Path(runs_dir) / scenario / algo / f"seed{seed}"


def folder_state(path: Path) -> str:
    """absent (no folder or an empty one), finished (final.pt), partial (latest.pt only),
    or stale (files but no checkpoint: a start that stopped before its first save)."""
    if not path.is_dir() or not any(not _bookkeeping(p.name) for p in path.iterdir()):
        return "absent"
    ck = path / "checkpoints"
    if (ck / "final.pt").is_file():
        return "finished"
    if (ck / "latest.pt").is_file():
        return "partial"
    return "stale"


def external_library(config: dict[str, Any]) -> str | None:
    """The library that trained a run outside svmix (``learner.library`` of its config), or
    None for svmix's own runs."""
    learner = config.get("learner") if isinstance(config, dict) else None
    lib = learner.get("library") if isinstance(learner, dict) else None
    return str(lib) if lib else None


def is_finished(path: Path, config: dict[str, Any]) -> bool:
    """A svmix run is finished when checkpoints/final.pt is written; a run of another
    library (`external_library`) when its summary.json is."""
    if (path / "checkpoints" / "final.pt").is_file():
        return True
    return external_library(config) is not None and (path / "summary.json").is_file()


def _bookkeeping(name: str) -> bool:
    """The lock file and writers' temporary files: not part of a run."""
    return name == ".lock" or (name.startswith(".") and name.endswith(".tmp"))


def check_start(path: Path, overwrite: bool, resume: bool) -> str:
    """The folder's state, after refusing a start that would lose or block results.
    Touches nothing."""
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"run folder {path} is a file, not a folder")
    state = folder_state(path)
    if resume:
        if state == "absent":
            raise FileNotFoundError(f"cannot resume: no run folder {path} (drop --resume to "
                                    "start it)")
        if state == "stale":
            raise FileNotFoundError(
                f"cannot resume: {path} has no checkpoint (the earlier start stopped before "
                "its first one); pass --overwrite instead of --resume to start it again")
    elif state != "absent" and not overwrite:
        hint = {"stale": "it holds no checkpoint (an earlier start stopped before its first "
                         "one); pass --overwrite to start it again",
                "finished": "the run is finished; pass --overwrite to replace it or --resume "
                            "--episodes N to extend it",
                }.get(state, "pass --resume to continue it or --overwrite to replace it")
        raise FileExistsError(f"run folder {path} already exists: {hint}")
    return state


class RunFolder:
    """Creating a run folder so that a failed start leaves the disk as it was.

    ``begin`` moves an old run's files aside (``--overwrite``) and creates the folder;
    ``commit``, called after the new run's first checkpoint, deletes the old run;
    ``rollback`` removes what this start created and moves the old run back. The old run
    waits in a hidden sibling folder, which `svmix report` does not read. The folder itself
    and its ``.lock`` stay in place throughout, so the writer's lock holds across the swap.
    ``created``: the folder is new (its lock created it): a rollback removes it.
    """

    def __init__(self, path: Path, created: bool = False):
        self.path = path
        self.aside = path.parent / f".{path.name}.replaced"
        self.created = created
        self.moved = False

    def _entries(self, folder: Path) -> list[Path]:
        return [p for p in folder.iterdir() if not _bookkeeping(p.name)]

    def begin(self, replace: bool) -> None:
        if not self.path.exists():
            self.created = True
        if replace and self.path.is_dir() and self._entries(self.path):
            if self.aside.exists():  # left by a start that was killed outright
                shutil.rmtree(self.aside)
            self.aside.mkdir()
            self.moved = True
            for p in self._entries(self.path):
                p.rename(self.aside / p.name)
        (self.path / "checkpoints").mkdir(parents=True, exist_ok=True)

    def commit(self) -> None:
        if self.moved:
            shutil.rmtree(self.aside, ignore_errors=True)
            self.moved = False
        self.created = False

    def rollback(self) -> None:
        if self.created or self.moved:
            for p in self._entries(self.path) if self.path.is_dir() else []:
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)
        if self.moved:
            for p in list(self.aside.iterdir()):
                p.rename(self.path / p.name)
            self.aside.rmdir()
        self.created = self.moved = False


def check_writable_dir(path: str | Path, flag: str) -> None:
    """A one-line error naming ``flag`` unless ``path`` is (or can be made) a writable
    folder. Creates nothing."""
    p = Path(path)
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        where = "" if probe == p else f" ({probe} is a file)"
        raise NotADirectoryError(f"{flag} {path}: not a folder{where}")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"{flag} {path}: {probe} is not writable")


def _tmp_path(path: Path) -> Path:
    """A temporary name no other writer uses (hidden, next to ``path``)."""
    import secrets
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp")


def _replace_from_tmp(path: Path, write) -> None:
    tmp = _tmp_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: Path, text: str) -> None:
    _replace_from_tmp(path, lambda tmp: tmp.write_text(text))


def save_checkpoint(obj: dict, path: Path, keep: int | None = None) -> Path:
    """A checkpoint written whole or not at all, with its content hash; with ``keep``, the
    ``keep`` newest are kept (see :func:`svmix.experiments.checkpoints.save`)."""
    from . import checkpoints
    return checkpoints.save(obj, path, keep=keep)


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """Rewrite the whole file (small files; a rewrite keeps it consistent with a checkpoint)."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    _replace_from_tmp(path, write)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _plain(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, np.generic):
        return o.item()
    return o


def config_yaml(config: dict) -> str:
    return yaml.safe_dump(_plain(config), sort_keys=False)


def write_config(path: Path, config: dict) -> None:
    atomic_write_text(path, config_yaml(config))


def read_config(path: Path) -> dict:
    with open(path) as f:
        return yaml.safe_load(f)


def read_json(path: Path) -> dict:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return d if isinstance(d, dict) else {}


def write_json(path: Path, obj: dict) -> None:
    atomic_write_text(path, json.dumps(_plain(obj), indent=2) + "\n")


def plot_curve(metric_rows: list[dict], path: Path, title: str,
               idm: dict | None = None) -> None:
    """Test U vs training episode: mean over the test episodes with a +-1 std band, and the
    IDM baseline on the same test traffic as a dashed line (``idm``: summary.json's
    idm_reference; for an IDM run the curve is the baseline itself)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_ep: dict[int, list[float]] = {}
    for r in metric_rows:
        by_ep.setdefault(int(r["episode"]), []).append(float(r["utility"]))
    eps = np.array(sorted(by_ep))
    mean = np.array([np.mean(by_ep[e]) for e in eps])
    std = np.array([np.std(by_ep[e]) for e in eps])
    n_tests = max(len(v) for v in by_ep.values())
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(eps, mean, marker="o", ms=3, label=f"test U, mean of {n_tests} test episodes")
    ax.fill_between(eps, mean - std, mean + std, alpha=0.25,
                    label="band: ±1 std across those test episodes")
    if idm is not None:
        ax.axhline(idm["utility_mean"], color="k", ls="--", lw=1.2,
                   label=f"IDM baseline {idm['utility_mean']:.3f} (same test traffic, "
                         f"{idm['episodes']} episodes)")
    else:
        ax.plot([], [], " ", label="IDM run: this curve is the IDM baseline")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("test utility U")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
