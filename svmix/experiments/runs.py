"""Run folders: ``<runs_dir>/<scenario>/<algo>/seed<k>/``.

Contents: config.yaml (resolved config, scenario fields included), metrics.csv (one row per
test episode), train.csv (one row per training episode), tb/ (TensorBoard), checkpoints/
(latest.pt at every evaluation, final.pt at the end), curve.png, summary.json.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["METRIC_COLUMNS", "TRAIN_COLUMNS", "DIAGNOSTICS", "run_dir", "prepare_run_dir", "write_csv",
           "read_csv", "write_config", "read_config", "plot_curve"]

METRIC_COLUMNS = ["episode", "test_index", "utility", "mean_speed", "collided", "length"]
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


def prepare_run_dir(path: Path, overwrite: bool, resume: bool) -> None:
    """Create the folder; refuse to touch an existing run unless resuming or overwriting."""
    if resume:
        if not (path / "checkpoints" / "latest.pt").is_file():
            raise FileNotFoundError(f"cannot resume: no checkpoint at {path / 'checkpoints' / 'latest.pt'}")
        return
    if path.exists() and any(path.iterdir()):
        if not overwrite:
            raise FileExistsError(
                f"run folder {path} already exists; pass --overwrite to replace it or --resume "
                "to continue it")
        shutil.rmtree(path)
    (path / "checkpoints").mkdir(parents=True, exist_ok=True)


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """Rewrite the whole file (small files; a rewrite keeps it consistent with a checkpoint)."""
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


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


def write_config(path: Path, config: dict) -> None:
    with open(path, "w") as f:
        yaml.safe_dump(_plain(config), f, sort_keys=False)


def read_config(path: Path) -> dict:
    with open(path) as f:
        return yaml.safe_load(f)


def write_json(path: Path, obj: dict) -> None:
    path.write_text(json.dumps(_plain(obj), indent=2) + "\n")


def plot_curve(metric_rows: list[dict], path: Path, title: str) -> None:
    """Test U vs training episode: mean over the test episodes with a +-1 std band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_ep: dict[int, list[float]] = {}
    for r in metric_rows:
        by_ep.setdefault(int(r["episode"]), []).append(float(r["utility"]))
    eps = np.array(sorted(by_ep))
    mean = np.array([np.mean(by_ep[e]) for e in eps])
    std = np.array([np.std(by_ep[e]) for e in eps])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(eps, mean, marker="o", ms=3)
    ax.fill_between(eps, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("training episodes")
    ax.set_ylabel("test utility U")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
