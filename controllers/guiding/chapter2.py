"""Chapter 2 guiding-functions strategies (thesis §2.3-§2.6).

Registry entries (``ENTRIES``):

* ``unicycle`` / ``guiding`` — the rectified-form strategy of §2.3 on the unicycle (§2.4),
  :class:`controllers.guiding.rectified_form.RectifiedFormStrategy`;
* ``fwd_car`` / ``guiding`` — the original car strategy of §2.6.1 (Subalgorithms 1 and 2 on
  the rectified extension, control deficiency two, §2.5),
  :class:`controllers.guiding.car.CarOriginalStrategy`;
* ``fwd_car`` / ``guiding-parallel`` — the simplified parallel-parking strategy of §2.6.2,
  :class:`controllers.guiding.car.CarParallelParking`.

Every entry takes the strategy's own parameters and the shared practicalities
(:data:`controllers.guiding.steps.PRACTICALITY_DEFAULTS`: input bounds, speed scaling,
tolerances, cycle bound).
"""

from __future__ import annotations

import math
from typing import Any

from controllers.guiding.car import CarOriginalStrategy, CarParallelParking
from controllers.guiding.rectified_form import RectifiedFormStrategy
from controllers.guiding.steps import PRACTICALITY_DEFAULTS, split_practicalities
from controllers.registry import ControllerSpec
from envs.drift_free import DriftFreeSystem


def make_rectified(system: DriftFreeSystem, **params: Any) -> RectifiedFormStrategy:
    """The §2.3 strategy for a system in rectified form (2.5); params: ``alpha`` + practicalities."""
    practical, own = split_practicalities(params)
    return RectifiedFormStrategy(system, practical=practical, **own)


def make_car_original(system: DriftFreeSystem, **params: Any) -> CarOriginalStrategy:
    """The car's original strategy (§2.6.1); params: ``alpha``, ``N``, ``mirror``, ``variant``
    + practicalities."""
    practical, own = split_practicalities(params)
    return CarOriginalStrategy(system, practical=practical, **own)


def make_car_parallel(system: DriftFreeSystem, **params: Any) -> CarParallelParking:
    """The car's parallel-parking strategy (§2.6.2); params: ``alpha``, ``phi_lim`` + practicalities."""
    practical, own = split_practicalities(params)
    return CarParallelParking(system, practical=practical, **own)


# Sampled-loop (physics) defaults; their effect is in docs/physics_parking.md. A unit input
# switched on and off at a 10 ms tick overshoots its surface by the vehicle's stopping
# distance, so the inputs are bounded (the bound scales the whole input, path unchanged) and
# the tolerances are at the level one tick of the bounded input moves the state
# (0.3 m/s x 10 ms = 3 mm).
# disturbance_tol is the stopping drift of the coordinates a step freezes; eps = 5e-5 is
# |x| <= 1 cm, inside the parking tolerance (envs.drift_free.ParkingTolerance: 2 cm, 1 deg).
_SAMPLED_TOLERANCES = {"switch_tol": 0.002, "impasse_tol": 0.005, "disturbance_tol": 0.02,
                       "eps": 5.0e-5}
UNICYCLE_SAMPLED = {**_SAMPLED_TOLERANCES, "input_bounds": (0.2, 0.3), "approach_time": 0.2,
                    "approach_floor": 0.1}
"""Turn rate <= 0.2 rad/s: at 0.3 rad/s a latched Step-1 turn overshoots theta = 0 by ~1 deg
(wheel torque limit while also driving) and Step 1 chatters on it (20 passes, failure).
approach_time = 0.2 s (floor 0.1), as for the car: even at the bounded rates the robot coasts
past each Step-1 surface (about 0.01 rad of heading after a turn, 0.007 m after a drive,
measured), and from starts a few centimetres off the parallel-parking case (x > 0, theta > 0)
Step 1 then alternated between its two surfaces in a limit cycle of that size, wider than
impasse_tol, until its pass bound failed the run (3 of 10 offset starts, docs/robustness.md).
Slowing down over the last 0.2 s before each surface removes the overshoot."""
CAR_ORIGINAL_SAMPLED = {**_SAMPLED_TOLERANCES, "input_bounds": (1.0, 0.3), "N": 10}
"""N = 10 repetitions of Subalgorithm 2: every repetition adds four sampled switches; with
N = 30 the cycle is 3x longer for no gain in accuracy (with the literal sizing, N = 5 leaves
y = 0.5 m unparked; the homogeneous sizing parks with N = 5 too, docs/guiding/chapter2.md)."""
CAR_PARALLEL_SAMPLED = {**_SAMPLED_TOLERANCES, "input_bounds": 0.3, "alpha": 1000.0,
                        "approach_time": 0.2, "approach_floor": 0.1, "filter_tau": 0.2}
"""alpha = 1000 keeps phi_star = alpha V(p) above the switch tolerance on the centimetre-sized
second cycle; with alpha = 10 the Step-3 steer (|phi_des| < switch_tol) is skipped and Step 4
drives with phi = 0, where theta cannot reach 0 (the car drives away). approach_time = 0.2 s
(floor 0.1): the car coasts ~2 cm past a switching surface at 0.3 m/s (0.02 rad of heading at
pi/4 steering, four impasse tolerances); reaching each surface at 0.03 m/s leaves millimetres
(docs/guiding/chapter2.md, "Parallel parking on the physics model"). filter_tau = 0.2 s
(measurement_filter.ModelFilter): Step 1 tests the heading against switch_tol and impasse_tol,
and a measured heading whose white noise is of that size sends Step 1 into its pi/4 heading
correction pass after pass (docs/robustness/mechanisms.md); the filter leaves 0.16 of that
noise and does not lag the moving state."""

ENTRIES: list[ControllerSpec] = [
    ControllerSpec(
        system="unicycle",
        name="guiding",
        family="guiding",
        section="thesis §2.3-§2.4 (Steps 1, 2a-2d; Theorem 2.1)",
        summary="Chapter 2 rectified-form strategy: reach T = {theta = x = 0}, turn by pi/2, "
                "drive to y = 0, turn back (dead-beat from ch2-fig2.1)",
        factory=make_rectified,
        # The thesis case ch2-fig2.1 uses alpha = 10 (the scenario passes it). As a default,
        # alpha = 10 leaves 12 of 30 random starts converging only like 1/k (each cycle maps
        # y to y cos^2(3y), docs/guiding/chapter2.md); the Step-2b turn ends at heading pi/2
        # whatever alpha is, so a large alpha costs nothing and parks 30/30 in one cycle.
        defaults={"alpha": 1.0e4, **PRACTICALITY_DEFAULTS},
        sampled_defaults=UNICYCLE_SAMPLED,
    ),
    ControllerSpec(
        system="fwd_car",
        name="guiding",
        family="guiding",
        section="thesis §2.5-§2.6.1 (extension (2.83)-(2.86), Subalgorithms 1 and 2)",
        summary="original car strategy: Subalgorithm 1 to T, theta raised and restored by N "
                "four-segment repetitions of Subalgorithm 2, drive to y = 0; V < 1e-3 after one "
                "cycle; repetitions sized by the car's homogeneous dilation (variant='literal': "
                "as printed)",
        factory=make_car_original,
        # eps = 1e-20 >= switch_tol^2 / 2: Subalgorithm 1 skips its x-step once |x| <= switch_tol
        # and no Step-2 cycle moves x, so a T point may keep |x| up to switch_tol; below that
        # V the cycles would repeat without progress (docs/guiding/chapter2.md).
        defaults={"alpha": 10.0, "N": 30, "mirror": True, "variant": "homogeneous",
                  **PRACTICALITY_DEFAULTS, "eps": 1e-20},
        sampled_defaults=CAR_ORIGINAL_SAMPLED,
    ),
    ControllerSpec(
        system="fwd_car",
        name="guiding-parallel",
        family="guiding",
        section="thesis §2.6.2 eq. (2.89)-(2.94)",
        summary="simplified parallel parking: one constant-steering arc phi_des = "
                "atan((1 - cos theta)/y) zeroes theta and y together (dead-beat), steering capped",
        factory=make_car_parallel,
        defaults={"alpha": 10.0, "phi_lim": math.pi / 4, "filter_tau": None,
                  **PRACTICALITY_DEFAULTS},
        sampled_defaults=CAR_PARALLEL_SAMPLED,
    ),
]
