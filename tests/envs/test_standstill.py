"""A MuJoCo vehicle at rest with zero input stays where it is, whatever its wheels' radii.

A real vehicle whose tyres differ in radius by a few per cent does not drive off at zero
throttle and zero steering rate: its brakes (here the drive servos holding their targets) and
its steering hold it, and its suspension keeps every wheel on the ground. On the MuJoCo
vehicles (no suspension) the ``wheel_radius`` perturbation (``experiments.perturbations``)
keeps every contact at the nominal height and the trailers hang on a ball coupling, so that
every wheel keeps its static load (statics: a level chassis on the same contact points carries
the same loads) and nothing moves.
"""

from __future__ import annotations

import numpy as np
import pytest
from standins import Constant

from envs import vehicle_env
from envs.vehicles import VEHICLES
from experiments import perturbations as P
from experiments import scenarios

DURATION = 10.0  # s at zero input
POSITION_TOL = 1e-3  # m, largest displacement of any position state
ANGLE_TOL = 1e-3  # rad, largest change of any angle state
LOAD_TOL = 0.02  # relative change of a wheel's static load

# Fresh draws (the CI fresh-world seeds) at the family's max strength, +-3 % per wheel.
SEEDS = ((31415, 0), (31415, 1), (31416, 0), (31417, 0))


def _stand(name: str, radius_scale: dict | None, x0) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
    """States, the final wheel loads and the angle mask of ``DURATION`` s at zero input."""
    env = vehicle_env.make(name)
    if radius_scale is not None:
        P.Perturbation.from_record({"family": "wheel_radius",
                                    "wheel_radius_scale": radius_scale}).apply_to_env(env)
    tr = env.rollout(Constant(np.zeros(env.system.m)), x0, DURATION, tol=-1.0)
    return tr.x, tr.channels["contact_force"][-1], env.system.angle_mask


def _assert_still(x: np.ndarray, angles: np.ndarray, what: str) -> None:
    moved = np.abs(x - x[0]).max(axis=0)
    assert moved[~angles].max() <= POSITION_TOL, f"{what}: positions moved {moved[~angles]}"
    assert moved[angles].max() <= ANGLE_TOL, f"{what}: angles moved {moved[angles]}"


@pytest.mark.slow
@pytest.mark.parametrize("name", VEHICLES)
def test_zero_input_stands_still_on_wheels_of_unequal_radii(name):
    scenario = scenarios.resolve(name, "parallel", backend="mujoco")
    x0 = np.zeros(len(scenario.x0))
    _, nominal, _ = _stand(name, None, x0)
    assert np.all(nominal > 0), f"{name}: a wheel carries no load at rest: {nominal}"
    for seed, index in SEEDS:
        record = P.sample("wheel_radius", "max", scenario, P.run_seed(seed, index)).record
        radii = record["wheel_radius_scale"]
        spread = max(radii.values()) - min(radii.values())
        assert spread > 1e-3  # the wheels do differ
        x, loads, angles = _stand(name, radii, x0)
        what = f"{name}, seed {seed} run {index}, radii {radii}"
        _assert_still(x, angles, what)
        np.testing.assert_allclose(loads, nominal, rtol=LOAD_TOL, err_msg=what)


@pytest.mark.slow
def test_the_fire_truck_does_not_fold_on_unequal_trailer_wheels():
    """The draw that folded the truck at zero input (fire truck, ``all``, tuning seed 1000,
    run 3): only its trailer wheels' radii, 1.0109 and 1.0127 of nominal; parked at
    ``y = 0.5``. With the three axles one rigid frame, the driven axle was lifted off the
    floor and the truck folded about its hitch by itself."""
    scenario = scenarios.resolve("fire_truck", "parallel", backend="mujoco")
    radii = P.sample("all", "moderate", scenario, P.run_seed(1000, 3)).record[
        "wheel_radius_scale"]
    trailer = {w: radii[w] for w in ("trailer_left", "trailer_right")}
    assert abs(trailer["trailer_left"] - trailer["trailer_right"]) > 1e-3
    x0 = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0]
    _, nominal, _ = _stand("fire_truck", None, x0)
    for scales in (trailer, radii):
        x, loads, angles = _stand("fire_truck", scales, x0)
        _assert_still(x, angles, f"fire truck, radii {scales}")
        np.testing.assert_allclose(loads, nominal, rtol=LOAD_TOL, err_msg=str(scales))
