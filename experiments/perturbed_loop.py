"""The control loop of the loop perturbation families: a controller seen through a delayed,
lagging, miscalibrated actuator and a noisy sensor (families ``actuator``, ``delay``, ``noise``
of ``experiments.perturbations``, which builds it from a run's record).

The wrapper runs once per control tick of every perturbed run, so its arithmetic is in plain
floats over the 2-6 inputs and states (numpy's small-array calls would cost more than the
arithmetic); every value is the same IEEE operation numpy performed elementwise.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Sequence

import numpy as np

from envs.control import Command, Controller
from envs.drift_free import DriftFreeSystem
from experiments.perturbation_ranges import PerturbationError

__all__ = ["PerturbedLoop"]


class PerturbedLoop:
    """A controller seen through a delayed, lagging, miscalibrated actuator and a noisy sensor.

    Called once per control period ``h`` (the MuJoCo env's control tick; on the kinematic
    backend every command carries ``until = t + h`` and no guards, so the ideal model is
    sampled at ``h`` too). At tick ``k`` (time ``t_k``):

    1. the inner controller sees ``x_k + n_k``, ``n_k ~ N(0, σ²)`` per state (position σ for
       non-angle states, angle σ for angles), and commands ``c_k`` (its input at ``t_k``);
    2. the command reaches the actuator ``D = i + f`` periods late (``0 <= f < 1``): over
       ``[t_k, t_k + h)`` the delayed piecewise-constant signal is ``c_{k-i}`` then, from
       ``t_k + (1 - f) h``, ``c_{k-i-1}``; before the start it is zero (vehicle at rest);
    3. each input ``j`` is realised with gain ``g_j`` through a first-order lag
       ``τ_j y' = g_j d - y`` (``y(0) = 0``), solved exactly over each constant piece.

    The input applied over the tick is the tick average of ``y``: the MuJoCo vehicles are
    velocity-actuated with integrated position targets, so the average rate gives the exact
    position reached at the end of the tick.
    """

    def __init__(self, inner: Controller, system: DriftFreeSystem, control_timestep: float,
                 gain: Sequence[float] | None = None, lag: Sequence[float] | None = None,
                 delay: float = 0.0, noise: tuple[float, float, int] | None = None) -> None:
        if not (control_timestep > 0 and math.isfinite(control_timestep)):
            raise PerturbationError(f"control_timestep must be a positive number of seconds, "
                                    f"got {control_timestep!r}")
        m = system.m
        self.inner, self.system = inner, system
        self.control_timestep = float(control_timestep)
        self.gain = np.ones(m) if gain is None else np.asarray(gain, dtype=float)
        self.lag = np.zeros(m) if lag is None else np.asarray(lag, dtype=float)
        if self.gain.shape != (m,) or self.lag.shape != (m,) or np.any(self.lag < 0):
            raise PerturbationError(f"gain and lag need {m} values (lags >= 0), got "
                                    f"{self.gain.tolist()} and {self.lag.tolist()}")
        if not (delay >= 0 and math.isfinite(delay)):
            raise PerturbationError(f"delay must be >= 0 control periods, got {delay!r}")
        self.delay = float(delay)
        self._whole = int(math.floor(self.delay))
        self._frac = self.delay - self._whole
        self.noise = noise
        self._gains = self.gain.tolist()
        self._lags = self.lag.tolist()
        if noise is not None:
            self._sigma = np.where(system.angle_mask, noise[1], noise[0]).tolist()
        self._reset_state()

    def _reset_state(self) -> None:
        m = self.system.m
        self._history: deque[list[float]] = deque(maxlen=self._whole + 2)
        self._y = [0.0] * m
        self._rng = np.random.default_rng(self.noise[2]) if self.noise is not None else None

    def measured(self, x: np.ndarray) -> np.ndarray:
        """The state the inner controller sees (draws the next noise sample)."""
        if self._rng is None:
            return np.array(x, dtype=float)
        xs = np.asarray(x, dtype=float).tolist()
        n = self._rng.standard_normal(len(xs)).tolist()
        return np.array([v + s * e for v, s, e in zip(xs, self._sigma, n)])

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        self._reset_state()
        self.inner.reset(self.measured(x0), t0)

    def _delayed(self, lag_back: int) -> list[float]:
        """The command issued ``lag_back`` ticks ago (zero before the first)."""
        if lag_back < len(self._history):
            return self._history[-1 - lag_back]
        return [0.0] * self.system.m

    def _through_lag(self, d: list[float], duration: float) -> list[float]:
        """Integral of ``y`` over a piece of constant actuator demand ``d``; advances ``y``."""
        out = []
        y = self._y
        for j, (g, tau) in enumerate(zip(self._gains, self._lags)):
            target = g * d[j]
            if tau == 0.0:
                out.append(target * duration)
                y[j] = target
                continue
            y0 = y[j]
            decay = math.exp(-duration / tau)
            out.append(target * duration + (y0 - target) * tau * (1.0 - decay))
            y[j] = target + (y0 - target) * decay
        return out

    def __call__(self, t: float, x: np.ndarray) -> Command:
        seen = self.measured(x)
        cmd = self.inner(t, seen.copy())
        # c_k: the command's input at t_k; a state feedback is evaluated at the state the
        # inner controller saw (the sensor's), as the physics loop does with its measurement.
        self._history.append(np.asarray(cmd.input(t, seen), dtype=float).tolist())
        h = self.control_timestep
        # Within the tick the delayed signal is the older command first, then the newer one.
        older, newer = self._delayed(self._whole + 1), self._delayed(self._whole)
        first = self._frac * h
        area = [0.0] * self.system.m
        if first > 0.0:
            area = [a + b for a, b in zip(area, self._through_lag(older, first))]
        area = [a + b for a, b in zip(area, self._through_lag(newer, h - first))]
        diagnostics = dict(cmd.diagnostics)
        return Command(u=np.array([a / h for a in area]), phase=cmd.phase,
                       diagnostics=diagnostics, until=t + h)
