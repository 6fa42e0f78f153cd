"""Checkpoint files: plain data only, a content hash inside, written so that neither a kill
nor a full disk ever leaves a torn ``latest.pt``, the last few kept.

Format: a ``torch.save`` file of tensors and plain containers (dict, list, tuple, str, int,
float, bool, None) only, RNG states included (numpy's as plain values, see
:func:`numpy_state_to_plain`), plus a ``svmix_checkpoint`` entry with the SHA-256 of
everything else (:func:`digest`). It is read with ``torch.load(weights_only=True)``: a file
that needs any other Python object is refused with one line that names it, and nothing in
it runs. Files written before this format (a pickled numpy RNG state, no hash) are read with
numpy's array reconstruction allowed and nothing else.

Writing (:func:`save`): a temporary file with a unique name in the same folder
(``.<name>.<pid>.<random>.tmp``), fsync, rename, fsync of the folder. With ``keep`` (how
``latest.pt`` is written), each checkpoint is first renamed to ``ckpt-<episode>.pt`` and
``latest.pt`` is then replaced by a hard link to it, so ``latest.pt`` is always a whole file
and the ``keep`` newest ``ckpt-*.pt`` are the fall-backs :func:`load_resumable` tries when
``latest.pt`` does not read back whole.
"""

from __future__ import annotations

import errno
import hashlib
import os
import pickle
import re
import secrets
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["META", "VERSION", "DEFAULT_KEEP", "CheckpointError", "plain", "digest", "save",
           "load", "load_resumable", "numbered", "numpy_state_to_plain",
           "numpy_state_from_plain", "fault_injection"]

META = "svmix_checkpoint"
VERSION = 2
#: checkpoints kept by default (latest.pt and the one before it)
DEFAULT_KEEP = 2
_NUMBERED = re.compile(r"^ckpt-(\d+)\.pt$")
#: environment variable that makes the checkpoint writer fail as a full disk does, once, at
#: the given training episode (fault-injection tests and benchmarks/chaos_sweep.py)
FAULT_ENV = "SVMIX_FAULT_CHECKPOINT_ENOSPC_AT"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used (one line: which file, why)."""


# -- plain data -------------------------------------------------------------------------

_SCALARS = (str, int, float, bool, type(None), bytes)


def plain(obj: Any, where: str = "checkpoint") -> Any:
    """``obj`` with numpy scalars and arrays turned into Python values and tensors; a
    TypeError (naming where) for anything a weights-only load would refuse."""
    if isinstance(obj, torch.Tensor):
        return obj.detach()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, _SCALARS):
        return obj
    if isinstance(obj, np.ndarray):
        a = obj.astype(np.int64) if obj.dtype.kind == "u" else obj
        return torch.from_numpy(np.ascontiguousarray(a).copy())
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, _SCALARS):
                raise TypeError(f"{where}: key {k!r} is not plain data")
            out[plain(k)] = plain(v, f"{where}/{k}")
        return out
    if isinstance(obj, (list, tuple)):
        vals = [plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
        return vals if isinstance(obj, list) else tuple(vals)
    raise TypeError(f"{where}: a {type(obj).__module__}.{type(obj).__qualname__} is not "
                    "plain data (a checkpoint holds tensors and plain containers only)")


def numpy_state_to_plain(state: tuple) -> dict:
    """np.random.get_state() (a tuple with a uint32 array) as plain values."""
    kind, key, pos, has_gauss, cached = state
    return {"bit_generator": str(kind), "key": torch.from_numpy(np.asarray(key, np.int64)),
            "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}


def numpy_state_from_plain(d: Any) -> tuple:
    """The inverse of :func:`numpy_state_to_plain` (a legacy tuple passes through)."""
    if isinstance(d, (tuple, list)):
        return tuple(d)
    key = d["key"].numpy() if isinstance(d["key"], torch.Tensor) else np.asarray(d["key"])
    return (d["bit_generator"], key.astype(np.uint32), int(d["pos"]), int(d["has_gauss"]),
            float(d["cached_gaussian"]))


def _feed(h, obj: Any) -> None:
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(b"T" + str(t.dtype).encode() + repr(tuple(t.shape)).encode())
        if t.numel():
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, dict):
        h.update(b"D" + struct.pack("<q", len(obj)))
        for k, v in obj.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, (list, tuple)):
        h.update((b"L" if isinstance(obj, list) else b"U") + struct.pack("<q", len(obj)))
        for v in obj:
            _feed(h, v)
    elif isinstance(obj, bytes):
        h.update(b"B" + struct.pack("<q", len(obj)) + obj)
    else:
        r = repr(obj).encode()
        h.update(b"S" + type(obj).__name__.encode() + struct.pack("<q", len(r)) + r)


def digest(obj: Any) -> str:
    """SHA-256 of a plain object's content (tensor bytes, dtypes, shapes, keys, values)."""
    h = hashlib.sha256()
    _feed(h, obj)
    return h.hexdigest()


# -- writing ------------------------------------------------------------------------------

def _fsync_path(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    except OSError:
        if not directory:
            raise
    finally:
        os.close(fd)


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp")


def numbered(folder: Path, episode: int) -> Path:
    return Path(folder) / f"ckpt-{int(episode):06d}.pt"


def _numbered_files(folder: Path) -> list[tuple[int, Path]]:
    out = []
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    for n in names:
        m = _NUMBERED.match(n)
        if m:
            out.append((int(m.group(1)), Path(folder) / n))
    return sorted(out, reverse=True)


_fault_done = False


def fault_injection(episode: int | None) -> None:
    """Raise ENOSPC once, at the training episode named by SVMIX_FAULT_CHECKPOINT_ENOSPC_AT
    (nothing otherwise)."""
    global _fault_done
    at = os.environ.get(FAULT_ENV)
    if at is None or _fault_done or episode is None:
        return
    if int(at) == int(episode):
        _fault_done = True
        raise OSError(errno.ENOSPC, f"No space left on device (injected by {FAULT_ENV})")


def _episode_of(obj: dict) -> int | None:
    try:
        return int(obj["counters"]["episodes"])
    except (KeyError, TypeError, ValueError):
        return None


def save(obj: dict, path: str | Path, keep: int | None = None) -> Path:
    """Write ``obj`` (plain data, see :func:`plain`) to ``path`` with its content hash.

    A unique temporary file, fsync, rename: a kill or an OSError (full disk) at any moment
    leaves the previous file whole (the temporary one is removed on an error). With ``keep``
    (>= 1), the file is ``ckpt-<episode>.pt`` and ``path`` a hard link to it; ``ckpt-*.pt``
    files beyond the ``keep`` newest (and any from episodes after this one: a run resumed
    from an earlier checkpoint) are removed. Returns the file written."""
    path = Path(path)
    folder = path.parent
    data = plain({k: v for k, v in obj.items() if k != META})
    data[META] = {"version": VERSION, "sha256": digest(data)}
    episode = _episode_of(data)
    target = numbered(folder, episode) if keep and episode is not None else path
    tmp = _tmp_name(target)
    link = None
    try:
        torch.save(data, tmp)
        fault_injection(episode if keep else None)
        _fsync_path(tmp)
        os.replace(tmp, target)
        if target != path:
            link = _tmp_name(path)
            try:
                os.link(target, link)
            except OSError:  # a filesystem without hard links: a copy
                shutil.copyfile(target, link)
                _fsync_path(link)
            os.replace(link, path)
        _fsync_path(folder, directory=True)
    finally:
        for t in (tmp, link):
            if t is not None:
                try:
                    os.unlink(t)
                except OSError:
                    pass
    if target != path:
        kept = 0
        for ep, f in _numbered_files(folder):
            if ep <= episode and kept < keep:
                kept += 1
                continue
            try:
                f.unlink()
            except OSError:
                pass
    return target


def remove_stale_temporaries(folder: str | Path) -> None:
    """Delete the temporary files of writers that died mid-write (call with the lock held)."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for n in names:
        if n.startswith(".") and n.endswith(".tmp"):
            try:
                os.unlink(Path(folder) / n)
            except OSError:
                pass


# -- reading ------------------------------------------------------------------------------

def _numpy_globals() -> list:
    """numpy's array reconstruction: what a pre-format-2 checkpoint's RNG state needs."""
    try:
        from numpy._core.multiarray import _reconstruct
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _reconstruct
    out = [_reconstruct, np.ndarray, np.dtype]
    out += [type(np.dtype(t)) for t in ("uint32", "int64", "float64", "uint64", "int32",
                                         "float32", "bool")]
    return out


def _refused_global(exc: Exception) -> str | None:
    m = re.search(r"GLOBAL ([\w.]+)", str(exc))
    return m.group(1) if m else None


def _first_line(exc: Exception) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


def load(path: str | Path) -> dict:
    """A checkpoint's content (without its hash entry), read back whole, or CheckpointError.

    Weights-only: a file that needs any Python object beyond tensors and plain containers
    is refused, naming it; nothing in it runs. A file of the current format must match its
    content hash; an older one (no hash) may hold numpy arrays and nothing else."""
    path = Path(path)
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        name = _refused_global(exc)
        legacy_ok = name is not None and name.split(".")[0] == "numpy"
        if not legacy_ok:
            raise CheckpointError(
                f"cannot read checkpoint {path}: refused, it needs the Python object "
                f"{name or '(unknown)'} to load, and a checkpoint may hold only tensors and "
                "plain containers (nothing in the file was run)") from None
        try:
            with torch.serialization.safe_globals(_numpy_globals()):
                data = torch.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError as exc2:
            raise CheckpointError(
                f"cannot read checkpoint {path}: refused, it needs the Python object "
                f"{_refused_global(exc2) or '(unknown)'} to load, and a checkpoint may hold "
                "only tensors and plain containers (nothing in the file was run)") from None
        except Exception as exc2:  # noqa: BLE001 - torn, truncated, foreign
            raise CheckpointError(f"cannot read checkpoint {path}: not a whole checkpoint "
                                  f"({_first_line(exc2)})") from None
        if isinstance(data, dict) and META in data:
            raise CheckpointError(f"cannot read checkpoint {path}: refused, a current-format "
                                  "checkpoint holding numpy objects was not written by svmix")
        return data
    except FileNotFoundError:
        raise CheckpointError(f"cannot read checkpoint {path}: no such file") from None
    except Exception as exc:  # noqa: BLE001 - torn, truncated, foreign
        raise CheckpointError(f"cannot read checkpoint {path}: not a whole checkpoint "
                              f"({_first_line(exc)})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"cannot read checkpoint {path}: not a checkpoint (a "
                              f"{type(data).__name__}, not a mapping)")
    meta = data.pop(META, None)
    if meta is not None:
        want = meta.get("sha256") if isinstance(meta, dict) else None
        if want != digest(data):
            raise CheckpointError(f"cannot read checkpoint {path}: its content hash does not "
                                  "match (the file is damaged)")
    return data


def candidates(folder: str | Path, name: str = "latest.pt") -> list[Path]:
    """``name`` then the ``ckpt-*.pt`` files, newest first, each file once."""
    folder = Path(folder)
    out, seen = [], set()
    for f in [folder / name] + [f for _, f in _numbered_files(folder)]:
        try:
            st = f.stat()
        except OSError:
            continue
        if (st.st_dev, st.st_ino) in seen:
            continue
        seen.add((st.st_dev, st.st_ino))
        out.append(f)
    return out


def load_resumable(folder: str | Path, name: str = "latest.pt"
                   ) -> tuple[dict, Path, list[str]]:
    """(checkpoint, its file, the problems of newer files skipped): the newest checkpoint
    that reads back whole, ``name`` first. CheckpointError when none does."""
    problems = []
    for f in candidates(folder, name):
        try:
            return load(f), f, problems
        except CheckpointError as exc:
            problems.append(str(exc))
    if not problems:
        raise CheckpointError(f"cannot resume: no checkpoint in {folder}")
    raise CheckpointError("cannot resume: no checkpoint reads back whole: "
                          + "; ".join(problems))
