"""What a real vehicle needs around the Chapter 2 algorithm (thesis §2.2-§2.6, Remarks 2.3-2.4).

:class:`Practicalities` holds them for the step machinery of ``controllers.guiding.steps``:
input bounds (scale, never clip), the speed scaling of Remark 2.3, tolerances for switching
surfaces, the impasse set and termination (Remark 2.4), the disturbance test that sends the
strategy back to Step 1, the bound on cycles and the approach factor of a sampled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["PRACTICALITY_DEFAULTS", "SPEED_SCALINGS", "Practicalities", "split_practicalities"]

SPEED_SCALINGS = ("none", "V")


@dataclass(frozen=True)
class Practicalities:
    """What a real vehicle needs around the thesis algorithm, with defaults.

    Attributes:
        input_bounds: largest magnitude of each input (scalar for all, or one per input);
            the whole input vector is scaled into them (direction kept, path unchanged, only
            re-timed). ``None``: unbounded (unit controls of the thesis).
        speed_scaling: ``"none"`` or ``"V"``: multiply every active control by the current
            guiding function V (Remark 2.3; the thesis' car simulation). Same path, but
            convergence becomes asymptotic in time.
        scale_period: with ``speed_scaling="V"``, the controller is asked again after this
            long so that the factor follows V (the ideal model re-evaluates; the path is the
            same because all controls share one positive factor).
        switch_tol: a step ends when its guard, signed by its value at the step's start, is
            ``<= switch_tol``; a step whose guard is already that small is skipped
            (docs/thesis/guiding_functions.md#common-primitives).
        impasse_tol: membership of the impasse set T is tested with this tolerance
            (Remark 2.4: practical stabilisation to a neighbourhood).
        eps: termination ``V(x) <= eps`` ("stop if p = 0"); the command is then zero input
            with phase ``"done"``.
        disturbance_tol: a step moves only some coordinates; if another one drifts from its
            value at the step's start by more than this, the state was pushed off the
            manoeuvre and the strategy re-enters Step 1.
        max_cycles: bound on Step-2 cycles (entries into Step 2b); exceeding it raises
            :class:`envs.control.ControllerFailure`.
        max_step1_passes: bound on consecutive Step-1 passes that end outside T.
        approach_time: ``None`` (off), or a time ``T`` [s]: near the zero of a step's guard
            every input is scaled by ``max(approach_floor, tau / T)``, ``tau`` the time to that
            zero at the current (bounded) rate. A retiming like Remark 2.3 (same path): a
            sampled vehicle reaches each switching surface at ``approach_floor`` of its speed,
            so it stops ``1/approach_floor`` times closer past the surface. Not a registry
            default of the ideal model (only of sampled loops that need it).
        approach_floor: the smallest factor of ``approach_time`` (in ``(0, 1]``).
    """

    input_bounds: float | tuple[float, ...] | None = None
    speed_scaling: str = "none"
    scale_period: float = 0.05
    switch_tol: float = 1e-10
    impasse_tol: float = 1e-8
    eps: float = 1e-22
    disturbance_tol: float = 1e-7
    max_cycles: int = 50
    max_step1_passes: int = 20
    approach_time: float | None = None
    approach_floor: float = 0.1

    def __post_init__(self) -> None:
        if self.speed_scaling not in SPEED_SCALINGS:
            raise ValueError(
                f"unknown speed_scaling {self.speed_scaling!r}; valid: {', '.join(SPEED_SCALINGS)}"
            )
        for name in ("scale_period", "switch_tol", "impasse_tol", "eps", "disturbance_tol"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in ("max_cycles", "max_step1_passes"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.approach_time is not None and not (
                self.approach_time > 0 and math.isfinite(self.approach_time)):
            raise ValueError(f"approach_time must be None or positive and finite, got "
                             f"{self.approach_time!r}")
        if not (0.0 < self.approach_floor <= 1.0):
            raise ValueError(f"approach_floor must be in (0, 1], got {self.approach_floor!r}")
        if self.impasse_tol < self.switch_tol:
            raise ValueError(
                f"impasse_tol ({self.impasse_tol}) must be >= switch_tol ({self.switch_tol}): a "
                f"state outside T must leave some Step-1 guard to cross"
            )


PRACTICALITY_DEFAULTS: dict = {
    "input_bounds": None,
    "speed_scaling": "none",
    "scale_period": 0.05,
    "switch_tol": 1e-10,
    "impasse_tol": 1e-8,
    "eps": 1e-22,
    "disturbance_tol": 1e-7,
    "max_cycles": 50,
    "max_step1_passes": 20,
    "approach_time": None,
    "approach_floor": 0.1,
}
"""The defaults of :class:`Practicalities` as registry parameters."""


def split_practicalities(params: dict) -> tuple[Practicalities, dict]:
    """Separate the :class:`Practicalities` fields from strategy-specific parameters."""
    names = {f.name for f in fields(Practicalities)}
    own = {k: params[k] for k in names if k in params}
    rest = {k: v for k, v in params.items() if k not in names}
    if isinstance(own.get("input_bounds"), list):
        own["input_bounds"] = tuple(own["input_bounds"])
    return Practicalities(**own), rest
