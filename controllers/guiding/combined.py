"""Guiding functions combined with sinusoidal steering (thesis §3.6).

When the frame S needs brackets of depth >= 2, the thesis adds virtual inputs along brackets,
builds the guiding functions for the extended (often Taylor-approximated) system and runs the
Chapter 3 strategy on it; every "move along the virtual field" is realised by whole periods of
sinusoids (thesis (3.104), :mod:`motions`), the step's guard re-evaluated after each period and
the first-order coordinates re-zeroed
(docs/thesis/guiding_functions.md#realising-a-virtual-motion).

Built here on the m-function machinery of :mod:`m_function` (the direct group's guiding
function ``V_A`` is split into one function per direct-group direction, each moved only by its
own direction, which is how the two-function strategy's Step 1 with one input at a time acts;
the bracket group keeps one function ``V_B`` paired with the drive). The Chapter 3
``two_function.TwoFunctionStrategy`` was not available when this was written.

* ``underwater_m2`` (thesis §3.6.1, (3.109)): yaw by ``u2 = sin, u3 = cos``, ``T = 1``; the
  9-step schedule of §2.8 is what the pairs below produce: yaw to ``pi/6`` and drive until
  ``y = 0``, yaw back; pitch to ``pi/6`` and drive until ``z = 0``, pitch back; drive ``x``.
* ``fire_truck`` (thesis §3.6.2, (3.119)): cab heading ``[g2, g3]`` by front steering ``sin``
  and drive ``cos``, ``T = 1``; ``V_A = (x1^2 + x2^2 + (x5 - x2 x3)^2)/2``,
  ``V_B = (x3^2 + x4^2 + x6^2)/2``.
* ``trailer_robot`` (thesis §3.6.3, (3.128)/(3.129)): ``[g1, g2]`` by ``u1 = sin, u2 = cos``
  and ``[g1, [g1, g2]]`` by ``u1 = k1 sin, u2 = k2 cos(2 w t)``; thesis ``k1 = 2``,
  ``k2 = 3``, ``T = 0.9`` (arbitrary start) or ``1.5`` (parking).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import sympy as sp

from controllers.guiding.m_function import MFunctionStrategy
from controllers.guiding.m_function_data import Direction, GuidingFunction, MFunctionData, Pair
from controllers.guiding.motions import Sinusoid
from controllers.registry import ControllerSpec
from envs.drift_free import DriftFreeSystem

__all__ = ["underwater_m2_data", "fire_truck_data", "trailer_robot_data", "make_strategy",
           "ENTRIES"]


def underwater_m2_data(system: DriftFreeSystem, T: float = 1.0) -> MFunctionData:
    """Underwater vehicle Model 2 (docs/thesis/models.md#underwater_m2): V_A split into roll, pitch,
    yaw (virtual ``[g2,g3]`` by (3.109)), ``V_B = (x^2 + y^2 + z^2)/2`` with the drive. Pairs
    (priority): yaw then drive for ``y`` (mu = y), pitch then drive for ``z`` (mu = z); both
    excursions at most ``pi/6`` as in the 9-step strategy (thesis §3.5.1)."""
    x, y, z, ph, th, ps = system.symbols
    yaw = Direction("[g2,g3]", motion=Sinusoid(m=3, a_input=1, b_input=2, k=1, T=T),
                    limit=math.pi / 6)
    dirs = (Direction("g1", input=0), Direction("g2", input=1),
            Direction("g3", input=2, limit=math.pi / 6), yaw)
    fns = (GuidingFunction("V_roll", 1, (ph,)), GuidingFunction("V_pitch", 2, (th,)),
           GuidingFunction("V_yaw", 3, (ps,)), GuidingFunction("V_B", 0, (x, y, z)))
    pairs = (Pair(2, 3, y, use_test=False), Pair(1, 3, z, use_test=False))
    return MFunctionData("underwater_m2", dirs, fns, pairs, order=(0, 1, 2, 3),
                         selection="priority", cleanup=(0, 1),
                         section="thesis §3.6.1 (3.105)-(3.109)")


def fire_truck_data(system: DriftFreeSystem, T: float = 1.0,
                    jackknife_margin: float | None = None,
                    y_compensation: bool = True) -> MFunctionData:
    """Fire truck, two functions + sinusoids (thesis §3.6.2, docs/thesis/models.md#fire_truck):
    direct group ``{g1, g2, [g2,g3]}`` with ``lambda_A = (x1, x2, x5 - x2 x3)``, bracket group with
    ``V_B = (x3^2 + x4^2 + x6^2)/2`` (drive). Pairs (priority): the virtual cab heading then
    drive for ``y`` (bracket ``[g3,[g2,g3]] ~ d_4 + d_6``), rear steering then drive for the
    trailer heading ``x6`` (bracket ``[g1, g3] ~ -d_6``).

    ``jackknife_margin`` [rad] (``None``: the thesis' strategy, every 2b with ``+1``): with the
    rear steering at zero the cab-trailer angle ``h = x5 - x6`` obeys ``dh/dx = -sin(h) /
    cos(x5)`` (the trailer row of ``g3``, (3.110)), so a Step-2c drive that moves ``y`` by
    ``dy`` at cab heading ``e`` (``y' = tan(e) x'``) multiplies ``tan(h/2)`` by ``exp(|dy| /
    sin|e|)`` when it is driven backward and divides it by as much forward. When the thesis'
    ``+1`` cab excursion ``e = min(limit, gain |y|)`` would give a backward 2c (``y > 0``) whose
    predicted final ``|h|`` exceeds the margin, 2b turns the cab the other way and 2c drives
    forward; and the rear steering is turned to ``sign(x6)``, from which the trailer pair's 2c
    drives forward (``x6' = -sin(x1 - h) sec(x1) sec(x5) x'``, ``h ~ -x6`` at the impasse) and
    never with ``x1 ~ h``, where the drive does not turn the trailer.

    ``y_compensation`` (``True``: the thesis' dead-beat bookkeeping of :mod:`m_function`): the
    y pair's 2c aims at ``y = rho * dlam``, ``rho`` the change of ``y`` per unit cab heading
    measured over its 2b (and the last 2d), so that 2d's higher-order motion of ``y`` (the
    bracket ``[[g2,g3],g3] ~ d_4 + d_6``) is compensated in advance. On a sampled vehicle the
    measured change also holds whatever moved the truck during 2b's periods (the drive's roll
    on a grade, ``y' = tan(x5) x'``), which 2d does not undo; ``False``: 2c aims at ``y = 0``
    and the next cycle, re-planned from the measured state, takes what 2d leaves."""
    x1, x2, x3, x4, x5, x6 = system.symbols
    cab_limit, y_gain = 0.4, 2.0
    cab = Direction("[g2,g3]", motion=Sinusoid(m=3, a_input=1, b_input=2, k=1, T=T),
                    limit=cab_limit)
    dirs = (Direction("g1", input=0, limit=0.6), Direction("g2", input=1, limit=0.6),
            Direction("g3", input=2), cab)
    fns = (GuidingFunction("V_rear", 0, (x1,)), GuidingFunction("V_front", 1, (x2,)),
           GuidingFunction("V_cab", 3, (x5 - x2 * x3,)),
           GuidingFunction("V_B", 2, (x3, x4, x6)))
    cab_sign = trailer_sign = None
    if jackknife_margin is not None:
        if not (isinstance(jackknife_margin, (int, float))
                and 0.0 < jackknife_margin < math.pi / 2):
            raise ValueError(f"jackknife_margin must be None or an angle in (0, pi/2) rad, got "
                             f"{jackknife_margin!r}")
        e = sp.Min(cab_limit, y_gain * sp.Abs(x4))
        h_end = 2 * sp.atan(sp.tan(sp.Abs(x5 + e - x6) / 2)
                            * sp.exp(sp.Abs(x4) / sp.Max(sp.sin(e), 1e-9)))
        cab_sign = sp.Piecewise((-1, sp.And(x4 > 0, h_end > jackknife_margin)), (1, True))
        trailer_sign = x6
    pairs = (Pair(2, 3, x4, use_test=False, gain=y_gain, excursion_sign=cab_sign,
                  compensate=bool(y_compensation)),
             Pair(0, 3, x6, use_test=False, excursion_sign=trailer_sign))
    return MFunctionData("fire_truck", dirs, fns, pairs, order=(0, 1, 2, 3),
                         selection="priority", cleanup=(0, 1),
                         section="thesis §3.6.2 (3.110)-(3.119)")


def trailer_robot_data(system: DriftFreeSystem, T: float = 0.9, k1: float = 2.0,
                       k2: float = 3.0) -> MFunctionData:
    """Car with trailer (thesis §3.6.3, docs/thesis/models.md#trailer_robot): direct group ``{g2,
    g3, g4}`` with ``lambda_A = (x3, x4 - x1 x3, x2 - x1 x4 + x1^2 x3 / 2)`` (printed V2), bracket
    function ``V_B = (x1^2 + (x2 - x5)^2)/2`` (printed V1) with the drive; ``g3`` by (3.128), ``g4``
    by (3.129). Pair ``(g4, g1)``: the lateral/trailer motion ``g4 ~ d_2 + d_5`` displaces y and the
    trailer heading together, then the drive aligns the trailer (mu = x2 - x5)."""
    x1, x2, x3, x4, x5 = system.symbols
    g3 = Direction("[g1,g2]", motion=Sinusoid(m=2, a_input=0, b_input=1, k=1, T=T), limit=0.5)
    g4 = Direction("[g1,[g1,g2]]",
                   motion=Sinusoid(m=2, a_input=0, b_input=1, k=2, a=k1, b=k2, T=T),
                   limit=0.2)
    dirs = (Direction("g1", input=0), Direction("g2", input=1), g3, g4)
    fns = (GuidingFunction("V_steer", 1, (x3,)), GuidingFunction("V_g3", 2, (x4 - x1 * x3,)),
           GuidingFunction("V_g4", 3, (x2 - x1 * x4 + x1**2 * x3 / 2,)),
           GuidingFunction("V_B", 0, (x1, x2 - x5)))
    pairs = (Pair(2, 3, x2 - x5, use_test=False, gain=1.0, excursion_sign=x5),)
    return MFunctionData("trailer_robot", dirs, fns, pairs, order=(0, 1, 2, 3), reach=x1,
                         selection="priority", cleanup=(0,),
                         section="thesis §3.6.3 (3.120)-(3.129)")


_DATA: dict[str, Callable[..., MFunctionData]] = {
    "underwater_m2": underwater_m2_data,
    "fire_truck": fire_truck_data,
    "trailer_robot": trailer_robot_data,
}

_MOTION_PARAMS = {"underwater_m2": ("T",),
                  "fire_truck": ("T", "jackknife_margin", "y_compensation"),
                  "trailer_robot": ("T", "k1", "k2")}


def make_strategy(system: DriftFreeSystem, **params: Any) -> MFunctionStrategy:
    """The combined strategy of ``system``; motion parameters (``T``, ``k1``, ``k2``) go to
    the data, the rest to :class:`MFunctionStrategy`."""
    if system.name not in _DATA:
        raise ValueError(f"no combined strategy for {system.name!r}; valid: {', '.join(_DATA)}")
    motion = {k: params.pop(k) for k in _MOTION_PARAMS[system.name] if k in params}
    return MFunctionStrategy(system, _DATA[system.name](system, **motion), **params)


_COMMON = {"alpha": 10.0, "tol": 1e-9, "eps": 1e-22, "max_cycles": 200, "bounds": None,
           "speed_scaling": False, "filter_tau": None, "progress_margin": 0.0}

# Sampled-loop (physics) defaults, chosen on envs.make(name, "mujoco") (10 ms control tick,
# guards ignored); the measurements are in docs/guiding/combined.md, "Physics backend".
# * tol: with the ideal 1e-9 Step 1 chatters on its first surface for ever: the trailer's
#   steering servo holds x3 only approximately under unit steering-rate steps (L V_steer = x3),
#   and the drive stops a few millimetres past L V_B = 0; 5e-3 is one tick of that overshoot.
# * eps = 5e-5: V <= eps is |x| <= 1 cm, inside the parking tolerance
#   (envs.drift_free.ParkingTolerance).
# * bounds: the thesis' sinusoids are not followed by the torque-limited drives: one period of
#   (3.129) at a = 2 m/s, b = 3 rad/s, T = 0.9 leaves the trailer far from the ideal
#   displacement, re-timed by 1/3 it follows it; the fire truck's cab sinusoid likewise needs
#   a re-timing by 1/2. A bound re-times a motion (same path per period,
#   m_function_numerics.compile_numerics), so it costs time, not displacement.
# * filter_tau: the guarded quantities of the bracket motions (the cab heading x5 - x2 x3, the
#   trailer's x4 - x1 x3) are read through the sensor; at the noise family's sigma their reading
#   scatters by about tol, so the error judged after a period, and the sign of the next one, are
#   decided by the noise (docs/robustness/mechanisms.md). The model-predicted filter
#   (measurement_filter.ModelFilter) cuts that scatter without the lag of a low-pass filter.
_SAMPLED_TOLERANCES = {"tol": 5e-3, "eps": 5e-5, "filter_tau": 0.2}
TRAILER_SAMPLED = {**_SAMPLED_TOLERANCES, "bounds": (0.4, 1.0), "bracket_reach": 0.3}
"""Drive <= 0.4 m/s, steering rate <= 1 rad/s: (3.129) re-timed by 1/5, (3.128) by 2/5. The
torque-limited drive gives the sinusoids' peak accelerations on flat ground, but not on a
grade, where the travel lost at the torque limit walks the car downhill period after period
(docs/robustness/mechanisms.md, the trailer robot under the fifteen families); the slower
timing leaves the drive a margin for the grade. Beyond ``|x1| = 0.3`` e1 drives before it
starts a bracket motion: the steering servo's error ``delta`` reads as ``x1 delta`` in
``x4 - x1 x3``, and with ``tol = 5e-3`` an error of 0.01-0.02 rad stays within ``tol`` only for
``|x1|`` below 0.25-0.5 m; farther out the periods cannot bring it within ``tol``
(docs/robustness/mechanisms.md, the trailer robot far from ``x1 = 0``)."""
FIRE_TRUCK_SAMPLED = {**_SAMPLED_TOLERANCES, "bounds": 0.5, "jackknife_margin": 1.3,
                      "y_compensation": False}
"""Every input <= 0.5: the cab sinusoid re-timed to T = 2 (x drift per period 3.6 mm). A Step 2c
predicted to raise the cab-trailer angle above 1.3 rad is driven forward (``fire_truck_data``):
a backward 2c leaves the angle close enough to the domain's 90 deg that a few centimetres of
drift on a slope cross it (docs/robustness/mechanisms.md, the fire truck's jackknife). The y
pair's 2c aims at ``y = 0`` (``y_compensation`` off): on a grade the cab periods of 2b roll the
truck, the 2b-measured change of ``y`` holds the roll, and a 2c aimed at compensating it drives
the trailer that much farther back (docs/robustness/mechanisms.md)."""

ENTRIES: list[ControllerSpec] = [
    ControllerSpec("underwater_m2", "guiding", "guiding", "thesis §3.6.1 (3.109)",
                   "guiding functions + yaw by sinusoids u2 = sin, u3 = cos (T = 1)",
                   make_strategy, {**_COMMON, "T": 1.0}),
    ControllerSpec("fire_truck", "guiding", "guiding", "thesis §3.6.2 (3.119)",
                   "two functions + cab heading [g2,g3] by sinusoids on (front steer, drive)",
                   make_strategy, {**_COMMON, "T": 1.0, "jackknife_margin": None,
                                    "y_compensation": True},
                   FIRE_TRUCK_SAMPLED),
    ControllerSpec("trailer_robot", "guiding", "guiding", "thesis §3.6.3 (3.128)-(3.129)",
                   "two functions + [g1,g2], [g1,[g1,g2]] by sinusoids (k1 = 2, k2 = 3)",
                   make_strategy, {**_COMMON, "T": 0.9, "k1": 2.0, "k2": 3.0,
                                    "bracket_reach": None}, TRAILER_SAMPLED),
]
