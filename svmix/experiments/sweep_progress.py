"""A progress bar over a sweep's runs, with an ETA, on stderr.

Home-made rather than tqdm because tqdm is not a dependency and one line is all we need. The
ETA is the mean wall time of the runs that actually ran (skipped ones cost nothing) times the
runs left, divided by the workers that will share them.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, TextIO


def fmt_duration(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


class Progress:
    def __init__(self, total: int, workers: int = 1, stream: TextIO | None = None,
                 enabled: bool = True, width: int = 24, tick_s: float = 1.0):
        self.total, self.workers, self.width = total, max(1, workers), width
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.counts = {"done": 0, "failed": 0, "skipped": 0, "interrupted": 0}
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

    def eta_s(self) -> float | None:
        left = self.total - self.finished
        if left <= 0:
            return 0.0
        if not self.ran_s:
            return None
        return sum(self.ran_s) / len(self.ran_s) * left / min(self.workers, left)

    def line(self) -> str:
        n, total = self.finished, max(1, self.total)
        fill = int(self.width * n / total)
        eta = self.eta_s()
        c = self.counts
        return (f"[{'#' * fill}{'.' * (self.width - fill)}] {n}/{self.total} runs | "
                f"done {c['done']} failed {c['failed']} skipped {c['skipped']} | "
                f"elapsed {fmt_duration(time.monotonic() - self.t0)} | "
                f"ETA {fmt_duration(eta) if eta is not None else '?'}")

    def update(self, result: dict[str, Any]) -> None:
        with self._lock:
            status = result.get("status", "failed")
            self.counts[status] = self.counts.get(status, 0) + 1
            if status in ("done", "failed") and result.get("wall_s"):
                self.ran_s.append(float(result["wall_s"]))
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
