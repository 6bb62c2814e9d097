"""A first-order filter of the measured state, predicted by the kinematic model.

The strategies of the thesis switch on the state: a step ends where a Lie derivative or a
coordinate crosses zero, and a bracket motion (thesis §3.6, (3.104)) is judged by the value of
its guarded quantity after each whole period. On a vehicle the state is measured with noise,
and near the zero of a switching function the noise decides the sign. A plain low-pass filter
lags the state by its time constant, so a step would stop that much past its surface and the
next one would come back: a relay with a lag, i.e. a limit cycle. The filter here does not lag
in motion: between two calls it moves its estimate along the drift-free model
``x' = G(x) u`` of the thesis with the input the strategy commanded, and then relaxes it
towards the measurement with time constant ``tau``,

    x_pred = x_hat + integral of G(x_hat) u over the sampling interval,
    x_hat  = x_pred + (1 - exp(-dt / tau)) * (y - x_pred)        (angles: wrapped innovation).

Noise of variance ``sigma^2`` per sample leaves ``sigma^2 k / (2 - k)`` in the estimate
(``k = 1 - exp(-dt/tau)``, a first-order recursion on white noise); a mismatch between the
commanded and the real motion (slip, actuator lag) is forgotten with time constant ``tau``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from controllers.guiding.motions import SinusoidLaw
from envs.angles import wrap_angle
from envs.control import Command
from envs.drift_free import DriftFreeSystem

__all__ = ["ModelFilter", "filter_gain", "noise_ratio"]

_FLOAT = np.dtype(float)

_SUBSTEP = 0.005
"""Longest Euler step [s] of the prediction between two calls."""


def _relaxation(is_angle: tuple[bool, ...]) -> Callable[[Sequence[float], Sequence[float], float],
                                                        list[float]]:
    """``(x, y, k) -> x + k (y - x)`` componentwise, the innovation ``y - x`` of an angle
    wrapped (``is_angle``), as one generated expression per component."""
    parts = [f"x[{i}] + k * _wrap(y[{i}] - x[{i}])" if angle else f"x[{i}] + k * (y[{i}] - x[{i}])"
             for i, angle in enumerate(is_angle)]
    namespace = {"_wrap": wrap_angle}
    exec(compile(f"def _relax(x, y, k):\n    return [{', '.join(parts)}]\n",
                 "<filter relaxation>", "exec"), namespace)
    return namespace["_relax"]


def filter_gain(dt: float, tau: float) -> float:
    """The weight ``1 - exp(-dt / tau)`` of a new measurement taken ``dt`` after the last."""
    if not (tau > 0 and math.isfinite(tau)):
        raise ValueError(f"filter time constant tau must be positive and finite, got {tau!r}")
    return 1.0 - math.exp(-max(dt, 0.0) / tau)


def noise_ratio(dt: float, tau: float) -> float:
    """Standard deviation of the estimate over that of white measurement noise sampled every
    ``dt``: ``sqrt(k / (2 - k))``, ``k = filter_gain(dt, tau)``."""
    k = filter_gain(dt, tau)
    return math.sqrt(k / (2.0 - k))


@dataclass
class ModelFilter:
    """The filter of the module docstring for one system.

    The estimate is kept as plain floats: the prediction's Euler steps are
    :meth:`~envs.drift_free.DriftFreeSystem.euler_step` (numpy's bits of ``x + h G(x) u``) and
    the relaxation is the same elementwise products and sums as numpy's, so the estimate is
    the one of the array arithmetic at a fraction of its cost per tick.

    Attributes:
        system: the drift-free model whose fields predict the motion between calls.
        tau: the filter's time constant [s].
    """

    system: DriftFreeSystem
    tau: float
    _x: list[float] | None = field(default=None, init=False, repr=False)
    _t: float = field(default=0.0, init=False, repr=False)
    _command: Command | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        filter_gain(0.0, self.tau)  # validates tau
        self._relax = _relaxation(tuple(bool(a) for a in self.system.angle_mask))
        # per sampling interval: (Euler substeps, their length, filter gain); a sampled loop
        # has a handful of intervals (its tick, up to the rounding of the clock)
        self._intervals: dict[float, tuple[int, float, float]] = {}
        self._held: tuple[np.ndarray, Callable] | None = None

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Start from the measurement ``x0`` at ``t0``, no command in force."""
        self._x = np.asarray(x0, dtype=float).tolist()
        self._t = float(t0)
        self._command = None

    def commanded(self, command: Command) -> None:
        """The command the strategy gave at the last :meth:`update` (used for the prediction)."""
        self._command = command

    def _held_steps(self, x: list[float], u: np.ndarray, h: float, steps: int) -> list[float]:
        """``steps`` Euler steps of length ``h`` with the constant input ``u``
        (:meth:`~envs.drift_free.DriftFreeSystem.held_euler_step`, the bits of
        ``euler_steps``), the step made once for a read-only array (the commands of one step
        share it), whose values cannot change."""
        held = self._held
        if held is not None and held[0] is u:
            step = held[1]
        elif not u.flags.writeable and u.base is None:
            step = self.system.held_euler_step(np.asarray(u, dtype=float).tolist())
            self._held = (u, step)
        else:  # an input of this call only
            return self.system.euler_steps(x, np.asarray(u, dtype=float).tolist(), h, steps)
        for _ in range(steps):
            x = step(x, h)
        return x

    def _interval(self, dt: float) -> tuple[int, float, float]:
        """Euler substeps, their length and the filter gain of the interval ``dt``, kept."""
        if len(self._intervals) >= 64:
            self._intervals.clear()
        steps = max(1, int(math.ceil(dt / _SUBSTEP)))
        got = self._intervals[dt] = (steps, dt / steps, filter_gain(dt, self.tau))
        return got

    def _predict(self, x: list[float], t0: float, steps: int, h: float) -> list[float]:
        """``x`` moved by ``steps`` Euler steps of length ``h`` from ``t0`` along the
        command in force, its input taken at each step's midpoint."""
        command = self._command
        law = command.u
        step = self.system.euler_step
        if command.feedback is None and not callable(law):
            # the same vector at every step
            return self._held_steps(x, np.asarray(law, dtype=float), h, steps)
        # a sinusoid's period gives its input as floats
        values = law.values if type(law) is SinusoidLaw else None
        for j in range(steps):
            s = t0 + (j + 0.5) * h
            if values is not None:
                u = values(s)
            else:
                u = command.input(s, np.array(x) if command.is_feedback else None).tolist()
            x = step(x, u, h)
        return x

    def update(self, t: float, y: np.ndarray) -> np.ndarray:
        """The estimate at ``t`` after the measurement ``y`` (the first call starts from it)."""
        return np.array(self.estimate(t, y))

    def estimate(self, t: float, y: np.ndarray | Sequence[float]) -> list[float]:
        """:meth:`update` as a new list of plain floats."""
        ys = y.tolist() if type(y) is np.ndarray and y.dtype is _FLOAT else \
            np.asarray(y, dtype=float).tolist()
        x, t0 = self._x, self._t
        if x is None:
            self.reset(ys, t)
            return list(self._x)
        dt = t - t0
        interval = self._intervals.get(dt)
        steps, h, k = self._interval(dt) if interval is None else interval
        command = self._command
        if command is not None and t > t0:
            if command.feedback is None and type(command.u) is np.ndarray:
                # _predict of a constant command (its input the same vector at every step)
                x = self._held_steps(x, command.u, h, steps)
            else:
                x = self._predict(x, t0, steps, h)
        estimate = self._relax(x, ys, k)
        self._x = estimate
        self._t = float(t)
        return list(estimate)
