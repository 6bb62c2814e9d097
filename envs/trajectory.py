"""What a closed-loop rollout returns, the same for the ideal model and for MuJoCo.

Both backends build a :class:`Trajectory` with a :class:`TrajectoryBuilder` (append samples
as the loop runs, then ``finish``), so the runner, the metrics and the recorder see one type.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

# Why a rollout ended. The runner reports these verbatim.
CONVERGED = "converged"  # ||x - x_set|| <= tol
TIMEOUT = "timeout"  # t_final reached before convergence
LEFT_DOMAIN = "left_domain"  # the state left the model's valid domain
DIVERGED = "diverged"  # ||x|| exceeded the divergence bound
NAN = "nan"  # a state or input became NaN / infinite
SIMULATOR_INSTABILITY = "simulator_instability"  # MuJoCo warning / integrator failure
CONTROLLER_FAILURE = "controller_failure"  # the controller raised ControllerFailure
STALLED = "stalled"  # commands that make no progress in time (ideal model)
CHATTERING = "chattering"  # more switches per window of simulated time than allowed (ideal model)
INTERRUPTED = "interrupted"  # KeyboardInterrupt: what ran so far is kept
BAD_INPUT = "bad_input"  # the scenario could not start (reported by the runner)
COLLISION = "collision"  # the vehicle touched an obstacle of its scene (physics)
WALL_LIMIT = "wall_limit"  # the run's wall-clock budget (--max-wall) ran out: what ran is kept

DEFAULT_TOL = {"kinematic": 1e-6, "mujoco": 2e-2}
"""The convergence tolerance on ``||x - x_set||`` of a rollout unless one is given, per backend.
The ideal model reaches the set point exactly (dead-beat strategies to 1e-9, sinusoid
combinations and exponential ones to about 1e-6); a physical vehicle that rolls on friction
contacts is within about a centimetre / 10 mrad."""

STATUSES = (CONVERGED, TIMEOUT, LEFT_DOMAIN, DIVERGED, NAN, SIMULATOR_INSTABILITY,
            CONTROLLER_FAILURE, STALLED, CHATTERING, INTERRUPTED, BAD_INPUT, WALL_LIMIT,
            COLLISION)

SAMPLE_BUDGET = 100_000
"""Samples a rollout keeps at most (about 1 kB each with their diagnostics). Past it, every
other kept sample is dropped and later ones are kept at the doubled stride, so a run of any
length holds between half the budget and the budget; the first sample of every phase (its
exact switch time), the sample before it, and the final state are always kept. The metrics
of such a run (path length, effort) are then those of the kept samples."""


class StopRun(BaseException):
    """Raised into a rollout's loop by its monitor to end the run now with ``status`` (e.g.
    ``wall_limit``), keeping the samples so far. A BaseException, so that no ``except
    Exception`` in a controller swallows it."""

    def __init__(self, status: str, reason: str) -> None:
        super().__init__(reason)
        self.status, self.reason = status, reason


SampleSource = Callable[[float], "tuple[int, Trajectory]"]
"""``samples_after(t)`` of a running rollout: the index of the first sample kept after time
``t`` and a :class:`Trajectory` of those samples (``TrajectoryBuilder.samples_after``)."""


def attach_source(monitor: object, source: SampleSource) -> None:
    """Hand a rollout's :data:`SampleSource` to its monitor if the monitor takes one (has an
    ``attach`` method: a streaming recorder reads every channel of the samples from it)."""
    hook = getattr(monitor, "attach", None)
    if hook is not None:
        hook(source)


def thinned(phases: list[str], n: int) -> list[int]:
    """The indices of ``n`` samples kept when a budget is exceeded: every other one, the
    first and the last, and both sides of every phase change (see :data:`SAMPLE_BUDGET`)."""
    keep = []
    for i in range(n):
        if (i % 2 == 0 or i == n - 1 or (i > 0 and phases[i] != phases[i - 1])
                or (i + 1 < n and phases[i + 1] != phases[i])):
            keep.append(i)
    return keep


@dataclass
class Trajectory:
    """A sampled closed-loop run.

    Sample k holds the time ``t[k]``, the measured kinematic state ``x[k]``, the input
    ``u[k]`` applied from ``t[k]`` on, the strategy phase and the diagnostics of the command in
    force at ``t[k]``. ``channels`` holds backend-specific series with the same first axis
    (``slip`` for physics, body poses for the recorder, ...).

    Attributes:
        backend: ``"kinematic"`` or ``"mujoco"``.
        status, reason: why the run ended (one of ``STATUSES``) and a sentence saying so.
        n_commands: controller calls made.
        switch_times: times at which a command ended on a guard (ideal model).
    """

    system: str
    backend: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    phase: list[str]
    diagnostics: dict[str, np.ndarray]
    channels: dict[str, np.ndarray]
    status: str
    reason: str
    n_commands: int = 0
    switch_times: list[float] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def x_final(self) -> np.ndarray:
        return self.x[-1]

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    def __len__(self) -> int:
        return len(self.t)

    def slip_speeds(self) -> np.ndarray | None:
        """The slip speed of every wheel at every sample, shape (N, wheels), from the physics
        channel ``slip``: a vector per wheel (along, across) is reduced to its magnitude;
        ``None`` without the channel (the ideal model rolls without slip)."""
        slip = self.channels.get("slip")
        if slip is None:
            return None
        slip = np.asarray(slip, dtype=float)
        if slip.ndim == 3:
            return np.linalg.norm(slip, axis=2)
        return np.abs(slip.reshape(len(slip), -1))

    def diagnostic_groups(self) -> dict[str, list[str]]:
        """The diagnostics named ``V…`` (guiding functions, thesis Ch. 2-3, and Lyapunov
        functions) under ``guiding``, the others under ``diagnostics``."""
        guiding = [k for k in self.diagnostics if k.startswith("V") or k.lower() == "lyapunov"]
        return {"guiding": guiding,
                "diagnostics": [k for k in self.diagnostics if k not in guiding]}

    def phase_changes(self) -> list[tuple[float, str, str]]:
        """``(t, from, to)`` for every change of the phase label along the samples."""
        out = []
        for k in range(1, len(self.phase)):
            if self.phase[k] != self.phase[k - 1]:
                out.append((float(self.t[k]), self.phase[k - 1], self.phase[k]))
        return out


class TrajectoryBuilder:
    """Accumulates samples in lists (cheap appends) and turns them into arrays once."""

    def __init__(self, system: str, backend: str, n: int, m: int,
                 max_samples: int = SAMPLE_BUDGET) -> None:
        self.system, self.backend, self.n, self.m = system, backend, n, m
        self.max_samples = max(int(max_samples), 4)
        self.monitor = None
        """Called as ``monitor(t, x, u, phase)`` on every sample (progress, wall budget,
        streaming)."""
        self._stride = 1
        self._offered = 0
        self._pending: tuple | None = None
        self._t: list[float] = []
        self._x: list[np.ndarray] = []
        self._u: list[np.ndarray] = []
        self._phase: list[str] = []
        self._diag: list[Mapping[str, float]] = []
        self._channels: dict[str, list[np.ndarray]] = {}
        self.n_commands = 0
        self.switch_times: list[float] = []
        self.meta: dict = {}

    def __len__(self) -> int:
        return len(self._t)

    def append(
        self,
        t: float,
        x: np.ndarray,
        u: np.ndarray,
        phase: str = "",
        diagnostics: Mapping[str, float] | None = None,
        **channels: np.ndarray,
    ) -> None:
        sample = (float(t), np.array(x, dtype=float, copy=True),
                  np.array(u, dtype=float, copy=True), phase, diagnostics or {},
                  {k: np.array(v, dtype=float, copy=True) for k, v in channels.items()})
        if self.monitor is not None:  # given the copies, which nothing changes later
            self.monitor(sample[0], sample[1], sample[2], phase)
        if self._stride > 1:
            self._offered += 1
            changed = bool(self._phase) and phase != self._phase[-1]
            if not changed and self._offered % self._stride:
                self._pending = sample  # kept if it turns out to be the last one
                return
            if changed and self._pending is not None:
                self._store(self._pending)
            self._pending = None
        self._store(sample)
        if len(self._t) > self.max_samples:
            self._thin()

    def _store(self, sample: tuple) -> None:
        t, x, u, phase, diagnostics, channels = sample
        self._t.append(t)
        self._x.append(x)
        self._u.append(u)
        self._phase.append(phase)
        self._diag.append(diagnostics)
        for name, value in channels.items():
            self._channels.setdefault(name, []).append(value)

    def _thin(self) -> None:
        n = len(self._t)
        keep = thinned(self._phase, n)
        if len(keep) > 3 * n // 4:  # phases changing at nearly every sample: halve anyway
            keep = [i for i in range(n) if i % 2 == 0 or i == n - 1]
        for name in ("_t", "_x", "_u", "_phase", "_diag"):
            values = getattr(self, name)
            setattr(self, name, [values[i] for i in keep])
        self._channels = {k: [v[i] for i in keep] for k, v in self._channels.items()}
        self._stride *= 2
        self._offered = 0
        self.meta["sample_stride"] = self._stride

    def finish(self, status: str, reason: str) -> Trajectory:
        if status not in STATUSES:
            raise ValueError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
        if self._pending is not None:
            self._store(self._pending)
            self._pending = None
        return self._build(0, status, reason)

    def samples_after(self, t: float) -> tuple[int, Trajectory]:
        """The samples kept so far with a time after ``t``, as the index of the first of them
        and a :class:`Trajectory` (status ``running``) of them alone: what a streaming
        recorder sends while the run goes on. A sample held back by the stride is left out
        (it may still be replaced)."""
        lo = bisect.bisect_right(self._t, t)
        return lo, self._build(lo, "running", "the run goes on")

    def _build(self, lo: int, status: str, reason: str) -> Trajectory:
        diag = self._diag[lo:] if lo else self._diag
        N = len(self._t) - lo
        keys: list[str] = []
        for d in diag:
            for k in d:
                if k not in keys:
                    keys.append(k)
        diagnostics = {
            k: np.array([float(d.get(k, math.nan)) for d in diag]) for k in keys
        }
        channels = {}
        for name, values in self._channels.items():
            if len(values) - lo != N:
                raise ValueError(f"channel {name!r} has {len(values)} samples, expected "
                                 f"{N + lo}")
            channels[name] = np.array(values[lo:] if lo else values)
        return Trajectory(
            system=self.system,
            backend=self.backend,
            t=np.array(self._t[lo:] if lo else self._t),
            x=np.array(self._x[lo:] if lo else self._x).reshape(N, self.n),
            u=np.array(self._u[lo:] if lo else self._u).reshape(N, self.m),
            phase=list(self._phase[lo:]),
            diagnostics=diagnostics,
            channels=channels,
            status=status,
            reason=reason,
            n_commands=self.n_commands,
            switch_times=list(self.switch_times),
            meta=dict(self.meta),
        )
