"""Episodes on a MuJoCo vehicle: where they start and when they end.

The closed loop of the runner (``VehicleEnv.rollout``) runs one experiment to its end; the
reinforcement-learning interfaces (the dm_control task of ``envs.physics`` with
``envs.suite``, the Gymnasium environments of ``envs.gym``) cut the same loop into episodes.
This module holds what those episodes share:

* :func:`parallel_start` — the parallel-parking start (:data:`PARKING_OFFSET` to the side);
* :func:`bay_start` — the perpendicular-parking start (:data:`BAY_OFFSET` ahead, across);
* :class:`StartRegion` — the random starts of ``reset(seed=...)``: the reference point
  uniform in a square around the set point, the heading uniform in an interval, every
  steering angle zero and every trailer in line with its tractor (hitch angles zero);
* :class:`EpisodeRules` — the end of an episode, checked on the measured state after every
  control tick, in this order: ``nan`` (a state that is not finite), ``left_domain`` (the
  model's domain, ``DriftFreeSystem.in_domain``, or the reference point farther than
  ``workspace`` from the set point), ``converged`` (the runner's rule: ``||x - x_set|| <= tol``
  has held for ``hold`` seconds), then ``timeout`` at ``time_limit`` (a truncation, not a
  termination). A MuJoCo warning during the tick ends the episode with
  ``simulator_instability``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs.drift_free import DriftFreeSystem
from envs.trajectory import CONVERGED, DEFAULT_TOL, LEFT_DOMAIN, NAN, TIMEOUT

__all__ = ["BAY_OFFSET", "PARKING_OFFSET", "StartRegion", "EpisodeRules", "Episode",
           "bay_start", "parallel_start"]

PARKING_OFFSET = 0.5
"""Lateral offset [m] of the parallel-parking starts (thesis Fig. 2.9 suggests y about 0.5)."""


def parallel_start(system: DriftFreeSystem, side: float = 1.0) -> np.ndarray:
    """The parallel-parking start of a vehicle: its reference point ``side * PARKING_OFFSET``
    to the side of the set point (``side`` is +1 for the left, -1 for the right), every heading
    and steering angle zero."""
    x = np.zeros(system.n)
    x[system.reference_point.position[1]] = side * PARKING_OFFSET
    return x


BAY_OFFSET = 1.5
"""Distance [m] of the bay start ahead of the set point: the vehicle's reference point in the
aisle in front of the bay (``envs.scenes``), clear of the parked vehicles beside it."""


def bay_start(system: DriftFreeSystem) -> np.ndarray:
    """The perpendicular-parking start of a vehicle: its reference point :data:`BAY_OFFSET`
    ahead of the set point, heading along the aisle (+90 deg), every trailer in line with its
    tractor and every steering angle zero; the bay is entered backwards."""
    x = np.zeros(system.n)
    ref = system.reference_point
    x[ref.position[0]] = BAY_OFFSET
    x[ref.heading] = math.pi / 2
    for i in system.indices("trailer_heading"):
        x[i] = math.pi / 2
    return x


@dataclass(frozen=True)
class StartRegion:
    """Random starts around the set point.

    Attributes:
        position: half-width [m] of the square in which the reference point is drawn.
        heading: half-width [rad] of the interval of the heading.
    """

    position: float = 1.0
    heading: float = math.pi / 4

    def sample(self, system: DriftFreeSystem, rng: np.random.Generator) -> np.ndarray:
        """A start for ``system``: reference point and heading uniform in the region, steering
        angles zero, trailer headings equal to the heading (hitch angles zero)."""
        x = system.set_point.astype(float).copy()
        ref = system.reference_point
        for i in ref.position:
            x[i] += rng.uniform(-self.position, self.position)
        if ref.heading is not None:
            x[ref.heading] += rng.uniform(-self.heading, self.heading)
            for i in system.indices("trailer_heading"):
                x[i] = x[ref.heading]
        return x


@dataclass(frozen=True)
class EpisodeRules:
    """When an episode ends (module docstring).

    Attributes:
        time_limit: simulated time [s] at which an episode is truncated.
        tol: convergence tolerance on ``||x - x_set||`` (the physics backend's default).
        hold: how long the tolerance must hold [s] (``VehicleEnv``'s ``convergence_hold``).
        workspace: largest distance [m] of the reference point from the set point.
    """

    time_limit: float = 60.0
    tol: float = DEFAULT_TOL["mujoco"]
    hold: float = 0.2
    workspace: float = 5.0

    def __post_init__(self) -> None:
        for name in ("time_limit", "tol", "workspace"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.hold) and self.hold >= 0):
            raise ValueError(f"hold must be a non-negative number of seconds, got {self.hold!r}")


class Episode:
    """The running check of :class:`EpisodeRules` over one episode."""

    def __init__(self, system: DriftFreeSystem, rules: EpisodeRules) -> None:
        self.system, self.rules = system, rules
        self._inside_since: float | None = None

    def reset(self) -> None:
        self._inside_since = None

    def error(self, x: np.ndarray) -> float:
        """``||x - x_set||``."""
        return float(np.linalg.norm(np.asarray(x, dtype=float) - self.system.set_point))

    def check(self, t: float, x: np.ndarray) -> str | None:
        """The status that ends the episode at time ``t`` with state ``x`` (``converged``,
        ``left_domain``, ``nan``, ``timeout``), ``None`` while it goes on."""
        x = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(x)):
            return NAN
        ref = self.system.reference_point
        if not self.system.in_domain(x) or (
                ref.position and math.hypot(*x[list(ref.position)]) > self.rules.workspace):
            return LEFT_DOMAIN
        if self.error(x) <= self.rules.tol:
            if self._inside_since is None:
                self._inside_since = t
            if t - self._inside_since >= self.rules.hold - 1e-12:
                return CONVERGED
        else:
            self._inside_since = None
        if t >= self.rules.time_limit - 1e-9:
            return TIMEOUT
        return None
