"""The contract between a feedback controller and the worlds it drives.

A controller is a stateful feedback over the *measured* state only::

    controller.reset(x0, t0)
    command = controller(t, x)        # at every control tick (physics) or switch (ideal model)

A :class:`Command` carries the kinematic input in exactly one of two forms,

* ``u`` — a constant vector, or a function ``u(t)`` of the absolute time (smooth open-loop
  pieces such as sinusoids), or
* ``feedback`` — a state feedback ``k(t, x)``: the input is re-evaluated at the current state
  all along the command, so that the ideal model integrates the closed loop
  ``x' = G(x) k(t, x)`` of a continuous law exactly instead of holding it between calls,

and the strategy phase (``"2b"``, …), diagnostics (guiding-function values ``V``, ``V1``…,
the interception error, …; a feedback command may add ``diagnose(t, x)``, evaluated at every
sample the ideal model records) and two ways of saying how long it is valid:

* ``guards`` — functions of the state whose zero ends the command (a switching surface of the
  strategy, or of a piecewise law given as ``feedback``: each piece is one command, so the
  switch lands on its surface). The ideal-model simulator locates the first zero crossing
  exactly and then asks the controller again with the state *on* the surface.
* ``until`` — the absolute time at which the command expires (end of a sampling period, of a
  sinusoid period, or the controller's next look at the state). The simulator asks again at
  exactly ``t == until``.

Either world gets the input through one call, ``command.input(t, x)``: ``x`` is the state at
``t`` (the integrator's on the ideal model, the measured one on the physics backend). A
feedback command needs it and raises ``ValueError`` without it; the other forms ignore it.

The physics backend calls the controller at its own control rate, evaluates
``command.input(t, x_measured)`` once per tick and ignores guards and ``until``; so a
controller must decide its phase from the measured state at every call (test its own
switching conditions), never from the assumption that it is called only on its surfaces.
A feedback command there gives exactly the input a held command computed from the same
measured state.

Nothing here imports a controller: `envs` defines the contract, `controllers` implement it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

_FLOAT = np.dtype(float)

CONTROL_TIMESTEP = 0.01
"""The control tick [s] of a sampled loop: the MuJoCo vehicles' default, the hold of the smooth
baselines' ``held`` variants and the tick of a perturbed loop on the ideal model."""

Guard = Callable[[np.ndarray], float]
"""A scalar function of the state; the command ends where it crosses zero."""

InputLaw = Callable[[float], np.ndarray]
"""Input as a function of the absolute time, for smooth open-loop pieces."""

FeedbackLaw = Callable[[float, np.ndarray], np.ndarray]
"""Input as a function ``k(t, x)`` of the absolute time and the current state (a state
feedback). It must not modify ``x``."""

Diagnose = Callable[[float, np.ndarray], Mapping[str, float]]
"""Diagnostics as a function of ``(t, x)`` along a feedback command."""


@dataclass
class Command:
    """One piece of input, valid until a guard crosses zero or the time ``until``.

    Give exactly one of ``u`` and ``feedback``.

    Attributes:
        u: the input vector (length m), or a function ``u(t)`` of the absolute time.
        phase: the strategy step that produced it, named as in the thesis (``"1"``, ``"2b"``…).
        diagnostics: named scalars to record (``V``, ``V1``, ``interception_error``, …), as
            at the command's start.
        guards: switching surfaces; the command ends at the first zero crossing of any of them.
        until: absolute time at which the command expires (``None``: no time limit).
        feedback: a state feedback ``k(t, x)`` (length-m vector) in place of ``u``.
        diagnose: optional ``(t, x) -> diagnostics`` of a feedback command; the ideal model
            records ``diagnostics`` updated with it at each sample inside the command.
    """

    u: np.ndarray | InputLaw | None = None
    phase: str = ""
    diagnostics: dict[str, float] = field(default_factory=dict)
    guards: Sequence[Guard] = ()
    until: float | None = None
    feedback: FeedbackLaw | None = None
    diagnose: Diagnose | None = None

    def __post_init__(self) -> None:
        if (self.u is None) == (self.feedback is None):
            given = "both" if self.u is not None else "neither"
            raise ValueError(f"a Command needs exactly one of u (a vector or u(t)) and "
                             f"feedback (k(t, x)); phase {self.phase!r} got {given}")
        if self.feedback is not None and not callable(self.feedback):
            raise ValueError(f"feedback must be a function k(t, x), got {self.feedback!r}")
        if self.diagnose is not None and self.feedback is None:
            raise ValueError("diagnose(t, x) belongs to a feedback command; give diagnostics "
                             "for a command with a fixed u")

    def input(self, t: float, x: np.ndarray | None = None) -> np.ndarray:
        """The input vector at absolute time ``t`` with the state ``x`` (needed by a feedback
        command, ignored otherwise)."""
        u = self.u
        if type(u) is np.ndarray and u.dtype is _FLOAT:
            return u  # what np.asarray(u, dtype=float) returns for it: u itself
        if self.feedback is not None:
            if x is None:
                raise ValueError(f"command of phase {self.phase!r} is a state feedback "
                                 f"k(t, x): call input(t, x) with the state")
            return np.asarray(self.feedback(t, x), dtype=float)
        if callable(u):
            return np.asarray(u(t), dtype=float)
        return np.asarray(u, dtype=float)

    def diagnostics_at(self, t: float, x: np.ndarray) -> dict[str, float]:
        """The diagnostics to record at ``(t, x)`` inside this command."""
        if self.diagnose is None:
            return self.diagnostics
        return {**self.diagnostics, **self.diagnose(t, x)}

    @property
    def is_feedback(self) -> bool:
        """Whether the input is a state feedback ``k(t, x)``."""
        return self.feedback is not None

    @property
    def time_varying(self) -> bool:
        """Whether the input is not one constant vector (``u(t)`` or a feedback)."""
        return self.feedback is not None or callable(self.u)


class ControllerFailure(RuntimeError):
    """Raised by a controller that cannot go on (e.g. its bound on cycles is exhausted).

    The runner ends the run with status ``"controller_failure"`` and this message as reason.
    """


@runtime_checkable
class Controller(Protocol):
    """A feedback: ``reset`` once, then one :class:`Command` per call."""

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None: ...

    def __call__(self, t: float, x: np.ndarray) -> Command: ...
