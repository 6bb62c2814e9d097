"""Watching a run as it goes: progress on stderr and a wall-clock budget.

A :class:`RunMonitor` is handed to ``env.rollout(..., monitor=...)`` by the runner and is
called on every sample with ``(t, x, u, phase)``. It looks at the clock every
:data:`CHECK_EVERY` samples only (a counter per sample is all a tick costs), prints a progress
line (simulated time, ``||x - x_set||``, phase, wall time, samples) once the run has taken
longer than ``progress_after`` seconds and then every ``progress_every`` seconds, and ends the
run with status ``wall_limit`` (:class:`~envs.trajectory.StopRun`) once ``max_wall`` seconds
have passed.
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO, Callable

import numpy as np

from envs.trajectory import WALL_LIMIT, StopRun, attach_source

__all__ = ["CHECK_EVERY", "RunMonitor"]

CHECK_EVERY = 64
"""Samples between two looks at the clock."""


class RunMonitor:
    """Progress and wall-clock budget of one run (see the module docstring).

    Args:
        set_point: the system's set point (the error printed is the distance to it).
        max_wall: seconds of wall time after which the run ends (``None``: no limit).
        progress: print progress lines to ``stream``.
        progress_after, progress_every: seconds before the first line and between lines.
        stream: where progress goes (default ``sys.stderr``).
        sink: called with every sample ``(t, x, u, phase)`` after the checks (the
            streaming recorder), and handed the rollout's sample source (:meth:`attach`).
    """

    def __init__(self, set_point: np.ndarray, max_wall: float | None = None,
                 progress: bool = False, progress_after: float = 3.0,
                 progress_every: float = 2.0, stream: IO[str] | None = None,
                 sink: Callable[[float, np.ndarray, np.ndarray, str], None] | None = None
                 ) -> None:
        if max_wall is not None and not (max_wall > 0 and math.isfinite(max_wall)):
            raise ValueError(f"max_wall = {max_wall!r}: must be a finite number of seconds > 0")
        self.set_point = np.asarray(set_point, dtype=float)
        self.max_wall = max_wall
        self.progress = progress
        self.progress_every = float(progress_every)
        self.stream = stream
        self.sink = sink
        self.samples = 0
        self.expired = False
        self.printed = False
        self._start = time.perf_counter()
        self._next_line = self._start + float(progress_after)

    def __call__(self, t: float, x: np.ndarray, u: np.ndarray, phase: str) -> None:
        self.samples += 1
        if not self.samples % CHECK_EVERY:
            self._check(t, x, phase)  # before the sample is streamed: a stop drops it
        if self.sink is not None:
            self.sink(t, x, u, phase)

    def attach(self, source: Callable) -> None:
        """Hand the rollout's sample source (``envs.trajectory.attach_source``) on to the
        sink, if it takes one (the streaming recorder)."""
        if self.sink is not None:
            attach_source(self.sink, source)

    def _check(self, t: float, x: np.ndarray, phase: str) -> None:
        now = time.perf_counter()
        wall = now - self._start
        if self.max_wall is not None and wall >= self.max_wall:
            self.expired = True
            raise StopRun(WALL_LIMIT, f"wall-clock budget of {self.max_wall:g} s (--max-wall) "
                                      f"used up at t = {t:.6g} s with ||x - x_set|| = "
                                      f"{self._error(x):.3g}")
        if self.progress and now >= self._next_line:
            self._next_line = now + self.progress_every
            stream = self.stream if self.stream is not None else sys.stderr
            print(f"nhpark: t = {t:.6g} s, ||x - x_set|| = {self._error(x):.3g}, phase "
                  f"{phase or '-'}, wall {wall:.0f} s, {self.samples} samples",
                  file=stream, flush=True)
            self.printed = True

    def _error(self, x: np.ndarray) -> float:
        return float(np.linalg.norm(np.asarray(x, dtype=float) - self.set_point))
