"""Parking scenes: the slot's and the bay's obstacles, collisions from real contacts,
clearance, and the bisection of the shortest slot and the narrowest bay."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import controllers
import envs
from envs.model import load_model
from experiments import runner, scenarios
from envs.episodes import BAY_OFFSET
from experiments.slot import shortest_slot, vehicle_length, vehicle_width


def _park(length: float, controller: str = "guiding-parallel", t_final: float = 60.0):
    env = envs.make("fwd_car", "mujoco", scene="slot", length=length)
    tr = env.rollout(controllers.make(env, controller),
                     scenarios.parking_cases("fwd_car")["parallel"], t_final, tol=0.02)
    return env, tr


def test_the_car_is_as_long_as_its_shell():
    # fwd_car.xml: the shell spans x = -0.15 .. 1.15 (the rear wheels, radius 0.15, at x = 0)
    assert vehicle_length("fwd_car") == pytest.approx(1.3)


def test_the_slot_leaves_the_given_gap_between_the_parked_vehicles():
    m = load_model("fwd_car", scene="slot", length=2.0)
    rear, front = m.geom("parked_rear").id, m.geom("parked_front").id
    gap = (m.geom_pos[front, 0] - m.geom_size[front, 0]) - (m.geom_pos[rear, 0] + m.geom_size[rear, 0])
    assert gap == pytest.approx(2.0)
    assert m.geom_pos[rear, 0] + m.geom_size[rear, 0] == pytest.approx(0.5 - 1.0)  # centred on the car
    # the open arena has no obstacles and the same wheel collisions as always
    assert "parked_rear" not in [load_model("fwd_car").geom(i).name
                                 for i in range(load_model("fwd_car").ngeom)]


def test_in_a_slot_three_car_lengths_long_parallel_parking_touches_nothing():
    env, tr = _park(3.0 * 1.3)
    scene = tr.meta["scene"]
    assert tr.status == "converged"
    assert scene["collisions"] == 0
    assert 0.0 < scene["min_clearance"] < 1.0


def test_a_run_that_touches_is_a_collision_whatever_its_final_error():
    _, tr = _park(1.6)
    assert tr.status == "collision"
    assert tr.meta["scene"]["collisions"] >= 1
    assert tr.meta["scene"]["min_clearance"] <= 0.0  # penetration while touching
    assert "touched parked_" in tr.reason


def test_the_run_summary_reports_collisions_and_clearance():
    scenario = scenarios.resolve("fwd_car", "parallel", backend="mujoco", t_final=3.0,
                                 backend_options={"scene": "slot", "length": 3.9})
    s = runner.execute(scenario).summary()
    assert s["scene"] == "slot" and s["collisions"] == 0 and s["min_clearance"] > 0
    open_run = runner.execute(scenarios.resolve("fwd_car", "parallel", backend="mujoco",
                                                t_final=1.0)).summary()
    assert open_run["scene"] == "open" and open_run["collisions"] is None


def test_the_bay_leaves_the_given_width_between_the_parked_vehicles_and_a_wall_behind():
    m = load_model("fwd_car", scene="bay", width=1.0)
    left, right, wall = (m.geom(n).id for n in ("parked_left", "parked_right", "wall"))
    width = ((m.geom_pos[left, 1] - m.geom_size[left, 1])
             - (m.geom_pos[right, 1] + m.geom_size[right, 1]))
    assert width == pytest.approx(1.0)
    assert m.geom_pos[left, 1] + m.geom_pos[right, 1] == pytest.approx(0.0)  # centred on the car
    # the wall's face is curb_gap (0.1 m) behind the shell's rear (x = -0.15)
    assert m.geom_pos[wall, 0] + m.geom_size[wall, 0] == pytest.approx(-0.25)
    # the default bay: the car's width and 0.3 m on each side
    d = load_model("fwd_car", scene="bay")
    gap = ((d.geom_pos[d.geom("parked_left").id, 1] - d.geom_size[d.geom("parked_left").id, 1])
           - (d.geom_pos[d.geom("parked_right").id, 1]
              + d.geom_size[d.geom("parked_right").id, 1]))
    assert gap == pytest.approx(vehicle_width("fwd_car") + 0.6)


def test_the_bay_start_is_in_the_aisle_heading_across():
    # the fire truck's model (x' = w1) holds the cab within 90 deg of the x-axis: no bay start
    assert "bay" not in scenarios.parking_cases("fire_truck")
    for vehicle in ("unicycle", "fwd_car", "trailer_robot"):
        sys_ = envs.systems.get(vehicle)
        x0 = np.array(scenarios.parking_cases(vehicle)["bay"])
        ref = sys_.reference_point
        assert x0[ref.position[0]] == BAY_OFFSET and x0[ref.position[1]] == 0.0
        assert x0[ref.heading] == pytest.approx(np.pi / 2)
        for i in sys_.indices("trailer_heading"):
            assert x0[i] == pytest.approx(np.pi / 2)
        sys_.check_state(x0)


def test_the_unicycle_backs_into_a_bay_without_touching_and_a_too_narrow_bay_is_touched():
    x0 = scenarios.parking_cases("unicycle")["bay"]
    env = envs.make("unicycle", "mujoco", scene="bay")
    tr = env.rollout(controllers.make(env, "guiding"), x0, 30.0, tol=0.02)
    assert tr.status == "converged" and tr.meta["scene"]["collisions"] == 0
    assert 0.0 < tr.meta["scene"]["min_clearance"] <= 0.3
    narrow = envs.make("unicycle", "mujoco", scene="bay", width=0.8 * vehicle_width("unicycle"))
    tr = narrow.rollout(controllers.make(narrow, "guiding"), x0, 30.0, tol=0.02)
    assert tr.status == "collision" and "touched parked_" in tr.reason


@pytest.mark.slow
def test_bisection_brackets_the_shortest_slot():
    r = shortest_slot("fwd_car", "guiding-parallel", resolution=0.4, t_final=60.0)
    assert r.shortest is not None
    parked = [t.length for t in r.trials if t.parked]
    failed = [t.length for t in r.trials if not t.parked]
    assert r.shortest == min(parked)
    assert all(f < r.shortest for f in failed)
    assert not failed or r.shortest - max(failed) <= 0.4


@pytest.mark.parametrize("argv,message", [
    (["--system", "brockett"], "no MuJoCo vehicle for system 'brockett'"),
    (["--system", "fwd_car", "--controller", "nope"], "unknown controller 'nope'"),
    (["--system", "fwd_car", "--resolution", "-1"], "--resolution must be a positive length"),
    (["--system", "fire_truck", "--scene", "bay"], "'fire_truck' has no bay start"),
    (["--system", "fwd_car", "--scene", "garage"], "invalid choice: 'garage'"),
])
def test_slot_command_refuses_bad_input_in_one_line(argv, message):
    out = subprocess.run([sys.executable, "-m", "experiments.cli", "slot", *argv],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert message in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("options,message", [
    ({"scene": "garage"}, "unknown scene 'garage'; valid: open, slot, bay"),
    ({"scene": "bay", "width": -0.5}, "bay width must be a positive number"),
    ({"scene": "slot", "length": 0.0}, "slot length must be a positive number"),
    ({"scene": "slot", "curb_gap": float("nan")}, "curb_gap must be >= 0"),
])
def test_bad_scene_options_are_named(options, message):
    with pytest.raises(ValueError, match=message):
        envs.make("fwd_car", "mujoco", **options)
