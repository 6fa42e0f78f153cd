"""One writer per run folder: an exclusive OS lock on ``<run>/.lock``.

Every command that writes a run folder (``svmix train`` with or without --resume or
--overwrite, each member of a population, each job of a sweep) holds
``fcntl.flock(LOCK_EX)`` on the folder's ``.lock`` file for as long as it writes. A second
writer is refused at once with one line naming the holder (PID, host, start time, command),
before anything of the folder changes. The kernel drops the lock when its process ends, a
``kill -9`` included, so there are no stale locks: a ``.lock`` file left by a killed process
is just a file.

The holder removes ``.lock`` when it lets go. A writer that opened the file just before that
notices it locked a file that is no longer the folder's (the inode differs) and tries again.

Readers (``svmix report``, ``svmix eval``) take no lock: :func:`holder` tells them, without
changing anything, whether a run is being written right now.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["LOCK_NAME", "RunLocked", "RunLock", "acquire", "holder", "describe",
           "IN_USE_PHRASE"]

LOCK_NAME = ".lock"
#: the words every refusal contains (the sweep recognises a refused job by them)
IN_USE_PHRASE = "is in use"


class RunLocked(OSError):
    """The run folder is locked by another live writer (one line: who, where, since when)."""

    def __init__(self, path: Path, info: dict | None):
        self.path = Path(path)
        self.info = info or {}
        super().__init__(f"run folder {path} {IN_USE_PHRASE}: {describe(self.info)}; "
                         "nothing was changed (wait for it to finish, or stop it first)")

    def __str__(self) -> str:
        return self.args[0]


def describe(info: dict | None) -> str:
    """'written by PID 123 on host h since 2026-01-01T00:00:00Z (svmix train ...)'."""
    info = info or {}
    if not info.get("pid"):
        return "written by another process (it has not recorded itself yet)"
    text = (f"written by PID {info.get('pid')} on {info.get('host', '?')} since "
            f"{info.get('started_utc', '?')}")
    if info.get("command"):
        text += f" ({info['command']})"
    return text


def _read_info(fd: int) -> dict:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        raw = os.read(fd, 65536).decode(errors="replace")
        d = json.loads(raw) if raw.strip() else {}
        return d if isinstance(d, dict) else {}
    except (OSError, ValueError):
        return {}


def _command(argv: list[str] | None) -> str:
    import shlex
    args = sys.argv[1:] if argv is None else argv
    text = "svmix " + " ".join(shlex.quote(a) for a in args)
    return text if len(text) <= 300 else text[:297] + "..."


@dataclass
class RunLock:
    """A held lock; :meth:`release` (or the end of the process) lets go."""

    path: Path                       #: the run folder
    fd: int | None
    #: folders that taking the lock created (the run folder and the parents above it that
    #: did not exist), deepest first; :meth:`release` with ``cleanup`` removes them if empty
    created: list[Path] = field(default_factory=list)

    @property
    def created_folder(self) -> bool:
        return bool(self.created) and self.created[0] == self.path

    def release(self, cleanup: bool = False) -> None:
        if self.fd is None:
            return
        try:
            lock_file = self.path / LOCK_NAME
            try:  # only our own file: a folder moved away holds someone else's now
                if os.stat(lock_file).st_ino == os.fstat(self.fd).st_ino:
                    os.unlink(lock_file)
            except OSError:
                pass
            if cleanup:
                for d in self.created:
                    try:
                        d.rmdir()
                    except OSError:  # not empty (or gone): leave it
                        break
        finally:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def acquire(path: str | Path, argv: list[str] | None = None, retry_s: float = 0.3
            ) -> RunLock:
    """Take the run folder's lock (creating the folder if needed) or raise RunLocked at
    once. ``retry_s``: how long a lock held only for a moment (a reader's probe) is
    waited for; a writer holds it far longer."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"run folder {path} is a file, not a folder")
    deadline = time.monotonic() + retry_s
    created: list[Path] = []
    while True:
        q = path
        while not q.exists():
            if q not in created:
                created.append(q)
            if q.parent == q:
                break
            q = q.parent
        path.mkdir(parents=True, exist_ok=True)
        lock_file = path / LOCK_NAME
        try:
            fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:  # the folder went away meanwhile (a rollback)
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                os.close(fd)
                raise
            if time.monotonic() < deadline:
                os.close(fd)
                time.sleep(0.02)
                continue
            info = _read_info(fd)
            os.close(fd)
            raise RunLocked(path, info) from None
        try:
            same = os.stat(lock_file).st_ino == os.fstat(fd).st_ino
        except OSError:
            same = False
        if not same:  # the holder removed it as we opened it: take the new one
            os.close(fd)
            continue
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "command": _command(argv)}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        return RunLock(path, fd, created)


def holder(path: str | Path) -> dict | None:
    """Who is writing the run folder now ({'pid', 'host', 'started_utc', 'command'}), or
    None when nobody is. Changes nothing (a shared lock probed and let go at once)."""
    lock_file = Path(path) / LOCK_NAME
    try:
        fd = os.open(lock_file, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                return _read_info(fd) or {"pid": None}
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def check_free(path: str | Path) -> None:
    """Raise RunLocked if another process writes the run folder now (touches nothing)."""
    info = holder(path)
    if info is not None:
        raise RunLocked(Path(path), info)
