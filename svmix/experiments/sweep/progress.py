"""A progress bar over a sweep's runs, with env-steps/s and an ETA, on stderr.

Home-made rather than tqdm because one line is all we need. The bar counts runs (population
members) finished. Throughput and the ETA come from the run folders themselves: every few
seconds :class:`RunWatcher` reads the last line of each unfinished run's train.csv (its
episode and env-step counters, written at every checkpoint), which costs two small reads per
run whatever the trainer. The ETA is the time so far times the episodes left over the
episodes trained in this sweep; until a train.csv shows progress it falls back to the mean
wall time per finished run (a population job's wall time shared among its members).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO


def fmt_duration(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


def last_counters(train_csv: Path) -> tuple[int, int] | None:
    """(episode, env_steps) of a train.csv's last row, reading its first line and its last
    4 KiB only; None when the file or the columns are not there."""
    try:
        with open(train_csv, "rb") as f:
            header = f.readline().decode(errors="replace").strip().split(",")
            size = os.fstat(f.fileno()).st_size
            f.seek(max(0, size - 4096))
            lines = f.read().decode(errors="replace").strip().splitlines()
    except OSError:
        return None
    if "episode" not in header or "env_steps" not in header or not lines:
        return None
    row = lines[-1].split(",")
    if len(row) != len(header) or row[0] == header[0]:
        return None  # only the header, or a row being written
    try:
        return (int(float(row[header.index("episode")])),
                int(float(row[header.index("env_steps")])))
    except ValueError:
        return None


class RunWatcher:
    """Episodes and env steps of the sweep's unfinished runs, read from their train.csv."""

    def __init__(self, episodes_by_run_dir: dict[str, int], every_s: float = 2.0):
        self.targets = dict(episodes_by_run_dir)
        self.every_s = every_s
        self.start = self._read()        # what earlier sweeps already trained
        self.now = dict(self.start)
        self._last = time.monotonic()

    def _read(self) -> dict[str, tuple[int, int]]:
        out = {}
        for d in self.targets:
            c = last_counters(Path(d) / "train.csv")
            out[d] = c if c is not None else (0, 0)
        return out

    def poll(self, force: bool = False) -> None:
        if force or time.monotonic() - self._last >= self.every_s:
            self._last = time.monotonic()
            self.now = self._read()

    def trained(self) -> tuple[int, int]:
        """(episodes, env steps) trained since the sweep started, over all runs."""
        eps = steps = 0
        for d, (e, s) in self.now.items():
            e0, s0 = self.start[d]
            if e >= e0:  # a run started over (--overwrite) counts from 0
                eps, steps = eps + e - e0, steps + s - s0
            else:
                eps, steps = eps + e, steps + s
        return eps, steps

    def episodes_left(self) -> int:
        return sum(max(0, t - self.now[d][0]) for d, t in self.targets.items())


class Progress:
    def __init__(self, total: int, workers: int = 1, stream: TextIO | None = None,
                 enabled: bool = True, width: int = 24, tick_s: float = 1.0,
                 watcher: RunWatcher | None = None):
        self.total, self.workers, self.width = total, max(1, workers), width
        self.watcher = watcher
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.counts = {"done": 0, "failed": 0, "skipped": 0, "interrupted": 0,
                       "running elsewhere": 0}
        self.ran_s: list[float] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker = None
        if self.tty:  # redraw so the elapsed time moves while long runs are in flight
            self._ticker = threading.Thread(target=self._tick, args=(tick_s,), daemon=True)
            self._ticker.start()

    @property
    def finished(self) -> int:
        return sum(self.counts.values())

    def steps_per_s(self) -> float | None:
        if self.watcher is None:
            return None
        el = time.monotonic() - self.t0
        steps = self.watcher.trained()[1]
        return steps / el if steps and el > 0 else None

    def eta_s(self) -> float | None:
        left = self.total - self.finished
        if left <= 0:
            return 0.0
        if self.watcher is not None:
            eps = self.watcher.trained()[0]
            if eps > 0:
                return (time.monotonic() - self.t0) * self.watcher.episodes_left() / eps
        if not self.ran_s:
            return None
        return sum(self.ran_s) / len(self.ran_s) * left / min(self.workers, left)

    def line(self) -> str:
        n, total = self.finished, max(1, self.total)
        fill = int(self.width * n / total)
        if self.watcher is not None:
            self.watcher.poll()
        eta = self.eta_s()
        sps = self.steps_per_s()
        c = self.counts
        return (f"[{'#' * fill}{'.' * (self.width - fill)}] {n}/{self.total} runs | "
                f"done {c['done']} failed {c['failed']} skipped {c['skipped']} "
                + (f"running elsewhere {c['running elsewhere']} "
                   if c.get("running elsewhere") else "") + "| "
                + (f"{sps:,.0f} env-steps/s | " if sps is not None else "")
                + f"elapsed {fmt_duration(time.monotonic() - self.t0)} | "
                f"ETA {fmt_duration(eta) if eta is not None else '?'}")

    def update(self, result: dict[str, Any]) -> None:
        with self._lock:
            status = result.get("status", "failed")
            self.counts[status] = self.counts.get(status, 0) + 1
            if status in ("done", "failed") and result.get("wall_s"):
                # a population job's wall time is shared by its members
                self.ran_s.append(float(result["wall_s"]) / max(1, result.get("job_size", 1)))
            if self.watcher is not None:
                self.watcher.poll(force=True)
            if not self.enabled:
                return
            if self.tty:
                self._draw()
            else:  # a log file: one line per finished run, no carriage returns
                self.stream.write(f"{self.line()} | {status}: {result.get('key')}\n")
                self.stream.flush()

    def _draw(self) -> None:
        self.stream.write("\r" + self.line() + "\x1b[K")
        self.stream.flush()

    def _tick(self, every: float) -> None:
        while not self._stop.wait(every):
            with self._lock:
                self._draw()

    def close(self) -> None:
        self._stop.set()
        if self.tty:
            with self._lock:
                self._draw()
                self.stream.write("\n")
                self.stream.flush()
