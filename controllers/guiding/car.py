"""Front-wheel-drive car: the Chapter 2 strategies of thesis §2.6.1-§2.6.2.

State ``(phi, x, y, theta)`` (catalogue order: steering angle, rear-axle position, heading),
inputs ``v1`` (steering rate) and ``v2`` (speed), wheelbase ``l = 1``:
``f1 = d_phi``, ``f2 = cos(theta) d_x + sin(theta) d_y + tan(phi) d_theta``.

The car has control deficiency two (thesis §2.5): the Chapter 2 strategy runs on the
first-order extension ``f1 v1 + f2 v2 + f3 v3`` with ``f3 = [f1, f2] = d_theta / cos^2(phi)``,
which the state/feedback change (2.84) rectifies to ``z = (phi, theta, x, y)``,
``z' = e1 u1 + e2 u2 + (cos z2 e3 + sin z2 e4) u3`` (:func:`extension_system`). Its impasse set
is (2.86) ``T = {phi = theta = x = 0}``; there only ``y`` is wrong, Step 2a always picks the
``theta`` direction, and "move along ``e2`` with ``x, y`` frozen" is produced on the real
inputs by a four-segment bracket sequence with state-dependent ends (Subalgorithm 2).

* :class:`CarOriginalStrategy` — Subalgorithm 1 (steer to T), then cycles of ``e2b`` (N
  repetitions of Subalgorithm 2), ``e2c`` (drive), ``e2d`` (N reversed repetitions) and
  Subalgorithm 1 again, with the resolutions of the printed text (corrections G3-G8);
  the repetitions are sized by the car's homogeneous dilation (``variant="homogeneous"``)
  or as printed (``variant="literal"``).
* :class:`CarParallelParking` — the simplified strategy (2.89)-(2.94): one circular arc of
  constant steering angle ``phi_des = atan((1 - cos theta)/y)`` brings ``theta`` and ``y`` to
  zero at the same instant; exact (dead-beat) on the ideal model.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np
import sympy as sp

from controllers.guiding.measurement_filter import ModelFilter
from controllers.guiding.primitives import sign
from controllers.guiding.steps import GuardedStep, Practicalities, StepStrategy
from envs.control import ControllerFailure
from envs.drift_free import DriftFreeSystem, Variable

PHI, X, Y, THETA = 0, 1, 2, 3
QUARTER_PI = math.pi / 4
HALF_PI = math.pi / 2
VARIANTS = ("homogeneous", "literal")
"""Sizings of Subalgorithm 2 in :class:`CarOriginalStrategy` (see its docstring)."""


def _check_car(system: DriftFreeSystem) -> None:
    if system.name != "fwd_car":
        raise ValueError(
            f"the Chapter 2 car strategies are written for 'fwd_car' (thesis §2.6), not "
            f"{system.name!r}"
        )


def extension_system() -> DriftFreeSystem:
    """The rectified extension (2.84) of the car: ``z = (phi, theta, x, y)``, inputs ``u1..u3``.

    ``z' = e1 u1 + e2 u2 + (cos z2 e3 + sin z2 e4) u3``, obtained from ``xi' = f1 v1 + f2 v2 +
    f3 v3`` by ``u = (v1, v3/cos^2(phi) + tan(phi) v2, v2)``; see :func:`car_inputs` for the
    way back. It is in rectified form (2.5), so
    :class:`controllers.guiding.rectified_form.RectifiedFormStrategy` runs on it; ``u2`` is
    virtual on the real car.
    """
    phi, th, x, y = (sp.Symbol(s, real=True) for s in ("phi", "theta", "x", "y"))
    return DriftFreeSystem(
        name="fwd_car_extension",
        title="front-wheel-drive car, rectified first-order extension (2.84)",
        source="thesis §2.6 eq. (2.83)-(2.86)",
        states=[
            Variable("phi", "steering angle [rad]", "steering"),
            Variable("theta", "heading [rad]", "heading"),
            Variable("x", "x of the rear-axle midpoint [m]"),
            Variable("y", "y of the rear-axle midpoint [m]"),
        ],
        inputs=[
            Variable("u1", "steering rate v1 [rad/s]"),
            Variable("u2", "heading rate v3/cos^2(phi) + tan(phi) v2 (virtual) [rad/s]"),
            Variable("u3", "forward speed v2 [m/s]"),
        ],
        fields=[
            sp.Matrix([1, 0, 0, 0]),
            sp.Matrix([0, 1, 0, 0]),
            sp.Matrix([0, 0, sp.cos(th), sp.sin(th)]),
        ],
    )


def car_state_to_extension(xi: np.ndarray) -> np.ndarray:
    """``(phi, x, y, theta) -> z = (phi, theta, x, y)`` (the state part of (2.84))."""
    return np.array([xi[PHI], xi[THETA], xi[X], xi[Y]], dtype=float)


def car_inputs(xi: np.ndarray, u: np.ndarray) -> tuple[float, float, float]:
    """Inverse of the feedback part of (2.84): ``(v1, v2, v3)`` from extension inputs ``u``.

    ``v1 = u1``, ``v2 = u3``, ``v3 = cos^2(phi) (u2 - tan(phi) u3)``; ``v3`` multiplies the
    bracket ``f3`` and has to be produced by bracket motions (thesis §2.5, (2.80)).
    """
    phi = float(xi[PHI])
    return float(u[0]), float(u[2]), math.cos(phi) ** 2 * (float(u[1]) - math.tan(phi) * float(u[2]))


def _coordinate(k: int):
    return lambda z: float(z[k])


def _heading_projection(z: np.ndarray) -> float:
    """``x cos(theta) + y sin(theta)``: ``xi^T f2`` without its steering term."""
    return float(z[X] * math.cos(z[THETA]) + z[Y] * math.sin(z[THETA]))


class _CarStrategy(StepStrategy):
    """Guiding functions (2.85) of the car and Subalgorithm 1 (thesis §2.6.1)."""

    steer_restarts_on_drift = True
    """Whether drift of ``x, y, theta`` during a pure steering step restarts Step 1 (see
    :class:`CarParallelParking` for why its steering steps do not)."""

    def __init__(self, system: DriftFreeSystem, alpha: float, practical: Practicalities) -> None:
        _check_car(system)
        if not (alpha > 1 and math.isfinite(alpha)):
            raise ValueError(f"alpha must be a finite number > 1 (thesis §2.3), got {alpha!r}")
        super().__init__(system, practical)
        self.alpha = float(alpha)

    def guiding_values(self, x: np.ndarray) -> dict[str, float]:
        """(2.85): ``V1 = phi^2/2``, ``V2 = theta^2/2``, ``V3 = (x^2 + y^2)/2``, ``V`` their sum."""
        # (phi, x, y, theta) as floats (PHI, X, Y, THETA = 0..3)
        phi, px, py, theta = x.tolist() if isinstance(x, np.ndarray) else x
        V1 = 0.5 * phi ** 2
        V2 = 0.5 * theta ** 2
        V3 = 0.5 * (px ** 2 + py ** 2)
        return {"V1": V1, "V2": V2, "V3": V3, "V": V1 + V2 + V3}

    def in_impasse_set(self, x: np.ndarray) -> bool:
        """(2.86) ``T = {phi = theta = x = 0}``, with the impasse tolerance."""
        tol = self.practical.impasse_tol
        return bool(max(abs(x[PHI]), abs(x[THETA]), abs(x[X])) <= tol)

    def _u(self, v1: float = 0.0, v2: float = 0.0) -> np.ndarray:
        return np.array([v1, v2], dtype=float)

    def _steer_to(self, phase: str, target: float, x: np.ndarray, **info: float) -> GuardedStep | None:
        """``v1 = sign(target - phi), v2 = 0`` until ``phi = target`` (None if already there)."""
        gap = target - float(x[PHI])
        if abs(gap) <= self.practical.switch_tol:
            return None
        return GuardedStep(phase, self._u(v1=sign(gap)), exits=[lambda z: target - float(z[PHI])],
                           frozen=[X, Y, THETA], info=dict(info),
                           restart_on_drift=self.steer_restarts_on_drift)

    def _drive_until(self, phase: str, guard, v2: float, **info: float) -> GuardedStep:
        return GuardedStep(phase, self._u(v2=v2), exits=[guard], frozen=[PHI], info=dict(info))

    def _subalgorithm_1(self, x: np.ndarray) -> Iterator[GuardedStep]:
        """Subalgorithm 1 (steer to T), repeated until the state is in T; ``x`` at its end.

        1a ``v1 = -sign(phi)``, ``v2 = -sign(xi^T f2)`` together, latched; 1b-1d (only if
        ``theta != 0`` after 1a, our reading) steer to ``pi/4``, drive until ``theta = 0``,
        steer back; 1e drive until ``x cos(theta) + y sin(theta) = 0`` (``x = 0``).
        """
        tol = self.practical.switch_tol
        while not self.in_impasse_set(x):
            self._count_step1_pass(x)
            xi_f2 = lambda z: _heading_projection(z) + float(z[THETA] * math.tan(z[PHI]))
            u = self._u()
            latches = []
            if abs(x[PHI]) > tol:
                u[0] = -sign(x[PHI])
                latches.append((0, _coordinate(PHI)))
            if abs(xi_f2(x)) > tol:
                u[1] = -sign(xi_f2(x))
                latches.append((1, xi_f2))
            if latches:
                x = yield GuardedStep("1a", u, latches=latches)
            if abs(x[THETA]) > tol:
                step = self._steer_to("1b", QUARTER_PI, x)
                if step is not None:
                    x = yield step
                x = yield self._drive_until("1c", _coordinate(THETA),
                                            -sign(x[THETA] * math.tan(x[PHI])))
                step = self._steer_to("1d", 0.0, x)
                if step is not None:
                    x = yield step
            if abs(_heading_projection(x)) > tol:
                x = yield self._drive_until("1e", _heading_projection, -sign(_heading_projection(x)))
        return x


class CarOriginalStrategy(_CarStrategy):
    """The original Chapter 2 strategy for the car (thesis §2.6.1).

    - e1: Subalgorithm 1 to a point ``p = (0, 0, y_p, 0)`` of T.
    - e2b: ``theta`` raised by ``Theta`` in N repetitions of Subalgorithm 2, each a
      four-segment bracket sequence: (i) steer to ``phi*``, (ii) drive until ``theta`` has
      moved by ``Theta/N``, (iii) steer back to 0, (iv) drive until
      ``(x - x_s) cos(theta) + (y - y_s) sin(theta) = 0``, ``(x_s, y_s)`` the position at the
      start of (i).
    - e2c: ``v2 = -sign(x cos(theta) + y sin(theta))`` until it is 0 (the extension's ``u3``).
    - e2d: ``theta`` back to 0 by N repetitions of Subalgorithm 2 with (ii) reversed, then
      Subalgorithm 1 to land in T, and the next cycle.

    Each repetition ends at the foot of the perpendicular from its start to the new heading
    line: it leaves the car ``(1 - cos(Theta/N))/tan(phi*)`` to the right of that line (to
    its left when mirrored), in e2b and e2d alike. Two sizings of ``(phi*, Theta)``:

    - ``variant="literal"`` (as printed): ``phi* = min{pi/4, |y_p|}``,
      ``Theta = min{pi/2, sqrt(alpha - 1)|y_p|}`` (the two exits of Step 2b on the
      extension: ``z^T[g2, g3] = 0`` at ``theta = pi/2`` and ``V = alpha V(p)``). Below
      ``|y_p| = pi/(2 sqrt(alpha - 1))`` every arc (ii) is ``sqrt(alpha - 1)/N`` long whatever
      ``|y_p|`` is: ``x`` swings by that much around a goal ``|y_p|`` away, and the 2N
      offsets remove only the fixed fraction ``(alpha - 1)/N`` of ``y_p`` per cycle (the
      extension's e2c, ``y_p -> y_p cos^2(Theta)``, almost nothing): the cycles keep their
      size and their ``8N + 2`` switches while ``y_p`` shrinks only by that fixed factor.
    - ``variant="homogeneous"`` (default): sized by the dilation under which the car is
      homogeneous near the goal (``phi``, ``x`` of weight 1, ``theta`` 2, ``y`` 3; ``l = 1``):
      ``phi* = min{pi/4, |y_p|^(1/3)}`` and ``Theta = min{pi/2, sqrt(N |y_p| tan(phi*))}``,
      at which the 2N offsets, ``Theta^2/(2 N^2 tan(phi*))`` each to leading order, add up to
      ``|y_p|``. For ``|y_p| >= pi/4`` both sizings are ``(pi/4, pi/2)``, the cycle of the
      thesis' "V < 1e-3 after one cycle", in which e2c removes ``y``; where ``Theta < pi/2``
      the offsets do, and what they leave is of higher order in ``|y_p|`` (super-linear
      convergence). The arcs and the swings of ``phi``, ``x`` and ``theta`` shrink like
      ``|y_p|^(1/3)``, ``|y_p|^(1/3)`` and ``|y_p|^(2/3)``. There is no ``V = alpha V(p)``
      exit: with ``|phi| <= pi/4`` a cycle of K repetitions inside ``V <= alpha V(p)`` moves
      ``y`` by at most ``~ K alpha y_p^2``, so that bound and a bounded number of switches per
      cycle exclude each other near the goal.

    Resolutions of the printed text (corrections G3-G7): increment ``1/N``; ``|y|`` of
    (i) is ``|y_p|`` of the last T point in e2b and e2d; start-referenced (iv);
    ``(alpha - 1)^(1/2)``; e2d by reversed Subalgorithm 2, not by Subalgorithm 1.
    ``speed_scaling="V"`` reproduces the thesis' simulation (all controls scaled by V).

    Args:
        system: the catalogued ``fwd_car``.
        alpha: ``> 1``, the excursion bound ``V = alpha V(p)`` of Step 2b on the extension
            (used by the literal sizing).
        N: repetitions of Subalgorithm 2 per half-cycle (the residual of the ``Theta = pi/2``
            cycle falls off like ``1/N``, that of ``V`` like ``1/N^2``).
        mirror: for ``y_p < 0`` run the mirror image (``phi* < 0``, ``theta`` lowered), so that
            the offsets of Subalgorithm 2 point towards ``y = 0``; ``False`` is the printed
            handedness.
        variant: ``"homogeneous"`` or ``"literal"``, the sizing of ``(phi*, Theta)`` above.
        practical: the shared practicalities.
    """

    def __init__(self, system: DriftFreeSystem, alpha: float = 10.0, N: int = 30,
                 mirror: bool = True, variant: str = "homogeneous",
                 practical: Practicalities | None = None) -> None:
        super().__init__(system, alpha, practical or Practicalities())
        self.mirror = bool(mirror)
        if not (isinstance(N, int) and N >= 1):
            raise ValueError(f"N (repetitions of Subalgorithm 2) must be an integer >= 1, got {N!r}")
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}; valid: {', '.join(VARIANTS)}")
        self.N = N
        self.variant = variant

    def sizing(self, y_p: float) -> tuple[float, float]:
        """``(phi*, Theta)`` of a cycle entered at ``|y_p|``, both ``>= 0`` (see the class)."""
        y = abs(float(y_p))
        if self.variant == "literal":
            return min(QUARTER_PI, y), min(HALF_PI, math.sqrt(self.alpha - 1.0) * y)
        phi_star = min(QUARTER_PI, y ** (1.0 / 3.0))
        return phi_star, min(HALF_PI, math.sqrt(self.N * y * math.tan(phi_star)))

    def _subalgorithm_2(self, phase: str, x: np.ndarray, phi_star: float, theta_target: float,
                        repetition: int) -> Iterator[GuardedStep]:
        """One repetition of Subalgorithm 2 (i)-(iv) moving ``theta`` to ``theta_target``."""
        info = {"repetition": float(repetition), "theta_target": theta_target}
        x_s, y_s = float(x[X]), float(x[Y])
        step = self._steer_to(f"{phase}.i", phi_star, x, **info)
        if step is not None:
            x = yield step
        # (ii) with phi = phi* > 0 the heading moves at tan(phi*) per unit of v2.
        gap = theta_target - float(x[THETA])
        if abs(gap) > self.practical.switch_tol:
            x = yield self._drive_until(f"{phase}.ii", lambda z: theta_target - float(z[THETA]),
                                        sign(gap) * sign(math.tan(x[PHI])), **info)
        step = self._steer_to(f"{phase}.iii", 0.0, x, **info)
        if step is not None:
            x = yield step
        back = lambda z: float((z[X] - x_s) * math.cos(z[THETA]) + (z[Y] - y_s) * math.sin(z[THETA]))
        if abs(back(x)) > self.practical.switch_tol:
            x = yield self._drive_until(f"{phase}.iv", back, -sign(back(x)), **info)
        return x

    def _program(self, x: np.ndarray) -> Iterator[GuardedStep]:
        N = self.N
        while True:
            x = yield from self._subalgorithm_1(x)
            p = np.array(x, copy=True)
            self._begin_cycle(p)
            hand = -1.0 if (self.mirror and p[Y] < 0) else 1.0
            phi_star, Theta = (hand * v for v in self.sizing(p[Y]))
            theta0 = float(x[THETA])
            for k in range(1, N + 1):
                x = yield from self._subalgorithm_2("2b", x, phi_star, theta0 + k * Theta / N, k)
            if abs(_heading_projection(x)) > self.practical.switch_tol:
                x = yield self._drive_until("2c", _heading_projection, -sign(_heading_projection(x)))
            theta1 = float(x[THETA])
            for k in range(1, N + 1):
                x = yield from self._subalgorithm_2("2d", x, phi_star, theta1 * (1 - k / N), k)


class CarParallelParking(_CarStrategy):
    """The simplified parallel-parking strategy (thesis §2.6.2, eq. (2.89)-(2.94)).

    With ``phi`` frozen, ``(y, theta)`` follow (2.89) ``y' = sin(theta) v2``,
    ``theta' = tan(phi) v2``; the steering ``c = tan(phi) = (1 - cos(theta0))/y0`` (2.92) with
    ``v2 = -sign(theta c)`` (2.93) brings ``theta`` and ``y`` to zero at the same instant, hence
    ``phi_des = atan((1 - cos theta)/y)`` (2.94).

    - 1: Subalgorithm 1 to ``p = (0, 0, y_p, 0)`` in T.
    - 2: ``v1 = 1, v2 = 1``, steering only up to ``|phi| = phi_lim`` (then ``v1 = 0``), until
      ``|phi_des| >= phi_star = min{alpha V(p), phi_lim/2}`` or ``|theta| >= pi/2`` (the stop
      rule of correction G10). ``phi_lim=None`` is the uncapped variant,
      ``phi_star = min{alpha V(p), pi/4}``.
    - 3: steer to ``phi_des``; 4: ``v2 = -sign(theta tan(phi))`` until ``theta = 0`` (then
      ``y = 0``); 5: steer to 0; 6: ``v2 = -sign(x)`` until ``x = 0``; repeated (through
      Subalgorithm 1, a no-op in T) if disturbances left the state off the origin.

    Args:
        system: the catalogued ``fwd_car``.
        alpha: ``> 1``; scales ``phi_star`` with ``V(p)`` (shallow manoeuvres near the goal).
        phi_lim: steering cap in ``(0, pi/2)`` (default ``pi/4``), or ``None`` (uncapped).
        filter_tau: ``None`` or 0 (the ideal model: the state is known), or the time constant
            [s] of a :class:`~controllers.guiding.measurement_filter.ModelFilter` through
            which the measured state passes before the strategy decides on it.
        practical: the shared practicalities.
    """

    def __init__(self, system: DriftFreeSystem, alpha: float = 10.0,
                 phi_lim: float | None = QUARTER_PI, practical: Practicalities | None = None,
                 filter_tau: float | None = None) -> None:
        super().__init__(system, alpha, practical or Practicalities())
        if phi_lim is not None and not (0.0 < phi_lim < HALF_PI):
            raise ValueError(f"phi_lim must be in (0, pi/2) or None (uncapped), got {phi_lim!r}")
        self.phi_lim = None if phi_lim is None else float(phi_lim)
        self._filter = None if not filter_tau else ModelFilter(system, float(filter_tau))

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        super().reset(x0, t0)
        if self._filter is not None:
            self._filter.reset(x0, t0)

    def __call__(self, t: float, x: np.ndarray):
        if self._filter is None:
            return super().__call__(t, x)
        command = self._decide(t, self._filter.estimate(t, x))
        self._filter.commanded(command)
        return command

    steer_restarts_on_drift = False
    """Steering steps (1b, 1d, 5) do not restart on drift of ``x, y, theta``: on a sampled
    vehicle that drift is the car's own stopping distance after the drive before (about
    ``disturbance_tol``), the steering target does not depend on it, and the next step reads
    the drifted state anyway. Restarting sent Subalgorithm 1 back to 1a with the steering
    still at ``pi/4``, where driving with it undid the heading just zeroed, pass after pass."""

    ARC_GAIN = 5.0
    """Step 4 steering feedback ``v1 = ARC_GAIN (phi_des(x) - phi) |v2|`` [1/m of travel]: a
    steering error decays over ~0.2 m of the arc, well inside the arcs of §2.6.2 (>= 1 m)."""
    ARC_FEEDBACK_FRACTION = 0.1
    """Step 4 holds the steering once ``|y|`` is below this fraction of its value at the start
    of the arc: (2.94) is 0/0 at the goal and its value there is dominated by measurement
    noise (sensitivity ``tan(phi) / |y|`` per metre of ``y``)."""

    @staticmethod
    def phi_des(x: np.ndarray) -> float:
        """(2.94) ``phi_des = atan((1 - cos theta)/y)``; ``+-pi/2`` at ``y = 0`` (its limit), so
        that a guard evaluated on a measured state never divides by zero."""
        y = float(x[Y])
        return math.copysign(math.atan2(1.0 - math.cos(x[THETA]), abs(y)), y)

    HEADING_GAIN = 2.0
    """Step 6 heading feedback ``tan(phi_ref) = -HEADING_GAIN theta v2`` [1/m]: a heading
    error decays over ~0.5 m of the drive (critically damped enough with ``ARC_GAIN``)."""

    def _servo(self, phi_ref: float, z: np.ndarray) -> float:
        """Steering rate per unit speed towards ``phi_ref`` (0 below ``switch_tol``)."""
        error = phi_ref - float(z[PHI])
        if abs(error) <= self.practical.switch_tol:
            return 0.0
        rate = self.ARC_GAIN * error
        # max(-1, min(1, rate)) as comparisons (a NaN rate gives 1, as min(1, nan) does)
        if not rate < 1.0:
            return 1.0
        return rate if rate > -1.0 else -1.0

    def _heading_feedback(self, v2: float):
        """Step 6 input at ``x``: ``v2`` with the steering holding ``theta`` at 0.

        Step 6 of §2.6.2 drives with ``phi = 0``, where ``theta`` stays constant on the ideal
        model (``theta = 0`` there after Step 4, so ``v1 = 0``: the thesis' step). On the
        vehicle, steering back in Step 5 and a realised curvature that is not zero at
        ``phi = 0`` (wheel-radius error) leave ``theta`` at ~0.01 rad; Subalgorithm 1 would
        correct that by steering to ``pi/4`` and back, which itself moves ``theta`` by about
        as much (no progress below the impasse tolerance). Heading errors up to
        ``impasse_tol`` are left alone (inside T).
        """
        def u(z: np.ndarray) -> list[float]:
            theta = float(z[THETA])
            phi_ref = 0.0
            if abs(theta) > self.practical.impasse_tol:
                phi_ref = math.atan(-self.HEADING_GAIN * theta * v2)
            return [float(self._servo(phi_ref, z)), float(v2)]

        return u

    def _arc_feedback(self, v2: float, y_start: float):
        """Step 4 input at ``x``: ``v2`` with the steering servoed to (2.94) at ``x``.

        On the ideal model the arc of (2.92) keeps ``phi_des(x)`` constant, equal to the
        steering that Step 3 set, so ``v1 = 0`` (errors below ``switch_tol`` are not acted
        on) and the step is the thesis' open-loop arc. On a vehicle whose realised curvature
        differs from ``tan(phi)`` (wheel-radius error, slip, actuator gain) the open-loop arc
        misses ``y = 0`` when ``theta = 0``; re-evaluating (2.94) along the way is the same
        law as feedback, so ``theta`` and ``y`` still vanish together.
        """
        floor = max(self.ARC_FEEDBACK_FRACTION * y_start, self.practical.impasse_tol)

        def u(z: np.ndarray) -> list[float]:
            if abs(float(z[Y])) <= floor:
                return [0.0, float(v2)]
            v1 = self._servo(self.phi_des(z), z)
            if self.phi_lim is not None:
                # Never steer past the cap (the arc's own phi_des is below it by Step 2).
                if abs(float(z[PHI])) >= self.phi_lim and sign(v1) == sign(float(z[PHI])):
                    v1 = 0.0
            return [float(v1), float(v2)]

        return u

    def _program(self, x: np.ndarray) -> Iterator[GuardedStep]:
        tol = self.practical.switch_tol
        while True:
            x = yield from self._subalgorithm_1(x)
            p = np.array(x, copy=True)
            self._begin_cycle(p)
            if self.phi_lim is None:
                phi_star = min(self.alpha * self.V(p), QUARTER_PI)
            else:
                phi_star = min(self.alpha * self.V(p), 0.5 * self.phi_lim)
            # Near the goal alpha V(p) becomes smaller than the steering resolution: an arc with
            # |phi_des| <= switch_tol would skip Step 3 and drive Step 4 on a near-straight line,
            # along which theta never returns to 0 (the car drives away). Keep the arc
            # resolvable; on the ideal model switch_tol is ~1e-10 and nothing changes.
            phi_star = max(phi_star, 10.0 * tol)
            tan_star = math.tan(phi_star)
            info = {"phi_star": phi_star}
            # |phi_des| >= phi_star  <=>  1 - cos(theta) >= tan(phi_star) |y|, written relative
            # to tan(phi_star) |y|: the absolute form is ~ alpha V(p) |y| (cubic in the distance)
            # and falls below switch_tol near the goal, where Step 2 would then be skipped and
            # the cycle would make no motion at all (the 50-cycle bound spent at V ~ eps).
            arc_ready = lambda z: 1.0 - (1.0 - math.cos(z[THETA])) / max(tan_star * abs(float(z[Y])),
                                                                         1e-300)
            heading_limit = lambda z: HALF_PI - abs(float(z[THETA]))
            exits = [arc_ready, heading_limit]
            if self.phi_lim is not None and abs(x[PHI]) < self.phi_lim:
                cap = self.phi_lim
                x = yield GuardedStep("2", self._u(1.0, 1.0),
                                      exits=[*exits, lambda z: cap - abs(float(z[PHI]))], info=info)
            if arc_ready(x) > tol and heading_limit(x) > tol:
                v1 = 0.0 if self.phi_lim is not None else 1.0
                x = yield GuardedStep("2", self._u(v1, 1.0), exits=exits, info=info)
            if abs(x[Y]) <= tol:
                raise ControllerFailure(
                    f"parallel parking: y = {x[Y]:.3g} at the end of Step 2, so phi_des (2.94) "
                    f"is undefined"
                )
            target = self.phi_des(x)
            info = {**info, "phi_des": target}
            # Step 3 steers to (2.94) evaluated at the current state: on a sampled vehicle the
            # car still rolls after Step 2 (stopping distance x tan(phi) ~ 0.02 rad of theta),
            # which moves the arc's target; a fixed target with a restart on that drift sent
            # the car back to Subalgorithm 1 from theta ~ 0.9, x ~ 1.2 m (a 20 s detour).
            gap = target - float(x[PHI])
            if abs(gap) > tol:
                x = yield GuardedStep("3", self._u(v1=sign(gap)),
                                      exits=[lambda z: self.phi_des(z) - float(z[PHI])],
                                      info=info)
            # A steering angle below the resolution cannot bring theta back to 0 on an arc
            # (the car would drive away on a near-straight line): skip Step 4 and let the next
            # cycle's Subalgorithm 1 zero theta; the cycle bound catches a lack of progress.
            if abs(x[THETA]) > tol and abs(math.tan(x[PHI])) > tol:
                v2 = -sign(x[THETA] * math.tan(x[PHI]))
                x = yield GuardedStep("4", self._u(0.0, v2), exits=[_coordinate(THETA)],
                                      feedback=self._arc_feedback(v2, abs(float(x[Y]))),
                                      info=info)
            step = self._steer_to("5", 0.0, x)
            if step is not None:
                x = yield step
            if abs(x[X]) > tol:
                v2 = -sign(x[X])
                x = yield GuardedStep("6", self._u(0.0, v2), exits=[_coordinate(X)],
                                      feedback=self._heading_feedback(v2))
