"""``nhpark bench``: lower bounds of the path, the replay controller, the structure of the
results (a tiny configuration; no timing is asserted, the machine may be loaded)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

import controllers
import envs
from controllers.baselines.reeds_shepp import reeds_shepp_length
from experiments import runner, scenarios
from experiments.bench import comparison, env_overhead, sensing_cost, speed, suite
from experiments.bench.config import BenchConfig

SPEED_KEYS = {"bare_steps_per_s", "closed_loop_steps_per_s", "recorded_steps_per_s",
              "closed_loop_over_bare"}
ROW_KEYS = {"system", "case", "controller", "env", "status", "final_error", "t_converged",
            "path_length", "path_ratio", "cusps"}


def test_minimum_turning_radius_is_wheelbase_over_tan_of_the_steering_limit():
    # fwd_car: l = 1 m, steering limit 1.0 rad (envs/fwd_car.py)
    assert comparison.minimum_turning_radius("fwd_car") == pytest.approx(1.0 / math.tan(1.0), 1e-12)


def test_unicycle_bound_is_the_euclidean_distance():
    bound, kind = comparison.path_lower_bound("unicycle", (1.0, 3.0, -4.0))  # (theta, x, y)
    assert kind == "euclidean"
    assert bound == pytest.approx(5.0, abs=1e-12)


def test_car_bound_is_reeds_shepp_and_exact_for_a_straight_line():
    # (phi, x, y, theta): 2 m straight behind the parking pose, heading along x
    bound, kind = comparison.path_lower_bound("fwd_car", (0.0, -2.0, 0.0, 0.0))
    assert kind == "reeds-shepp"
    assert bound == pytest.approx(2.0, abs=1e-9)
    # a lateral offset costs more than its Euclidean distance (no sideways motion)
    bound, _ = comparison.path_lower_bound("fwd_car", (0.0, 0.0, 0.5, 0.0))
    r = comparison.minimum_turning_radius("fwd_car")
    assert bound == pytest.approx(reeds_shepp_length((0.0, 0.5, 0.0), (0, 0, 0), r), 1e-12)
    assert bound > 0.5 + 0.1


def test_fire_truck_bound_uses_the_cab_pose():
    # (phi1, phi0, x, y, theta0, theta1): the cab's reference point and heading
    x0 = (0.0, 0.0, -1.0, 0.4, 0.0, 0.0)
    bound, kind = comparison.path_lower_bound("fire_truck", x0)
    r = comparison.minimum_turning_radius("fire_truck")
    assert kind == "reeds-shepp"
    assert bound == pytest.approx(reeds_shepp_length((-1.0, 0.4, 0.0), (0, 0, 0), r), 1e-12)


def test_reeds_shepp_follower_never_beats_the_lower_bound():
    # The follower drives Reeds-Shepp paths of radius 1 m >= the minimum radius 0.64 m, so its
    # path can only be longer than the shortest path for the minimum radius.
    row = comparison.comparison_row(("fwd_car", "parallel", "reeds-shepp", "kinematic"))
    assert row["status"] == "converged"
    assert row["cusps"] <= 2
    assert row["path_ratio"] >= 1.0 - 1e-9
    assert row["path_ratio"] == pytest.approx(row["path_length"] / row["lower_bound"], 1e-12)
    assert ROW_KEYS <= set(row)


def test_a_run_over_its_wall_limit_is_reported_not_raised():
    row = comparison.comparison_row(("unicycle", "parallel", "polar", "kinematic"), wall_limit=1e-3)
    assert row["status"] == "wall_limit"
    assert row["path_ratio"] is None


def test_replay_reproduces_a_physics_run_bit_for_bit_and_ends_where_it_ended():
    scenario = dataclasses.replace(
        scenarios.parking("unicycle", "parallel", controller="polar", backend="mujoco",
                          t_final=1.0), tol=-1.0)
    env, controller = runner.build(scenario)
    original = env.rollout(controller, scenario.x0, scenario.t_final, tol=-1.0)
    replay = speed.Replay(original)
    again = env.rollout(replay, scenario.x0, scenario.t_final + 5.0, tol=-1.0)
    assert again.status == "controller_failure"  # no command left after the recorded ones
    assert len(again) == len(original)
    assert again.x.tobytes() == original.x.tobytes()
    assert again.channels["slip"].tobytes() == original.channels["slip"].tobytes()


def test_speed_figures_step_the_same_physics_bare():
    out = speed.speed_figures("unicycle", horizon=0.3, repeats=1)
    assert SPEED_KEYS <= set(out)
    # bare stepping replays the closed loop's controls: it ends in the same state exactly
    assert out["bare_replays_run"] is True
    assert out["physics_steps"] == (10 + out["control_ticks"]) * 5  # settling 0.1 s + ticks
    assert all(out[k] > 0 for k in SPEED_KEYS)


def test_sensing_cost_times_every_estimating_mode_against_ideal_per_tick():
    """experiments/bench/sensing_cost.py: per mode and kind of inputs, the per-tick times and
    their ratio to ideal sensing; the ratio is of the same repeat's times, so it lies between
    the extremes of the per-repeat ratios."""
    out = sensing_cost.sensing_cost("fwd_car", horizon=0.3, repeats=2)
    assert out["controller"] == "guiding-parallel" and out["control_ticks"] == 30
    for kind in ("own", "replayed"):
        row = out[kind]
        for mode in sensing_cost.SENSING_MODES:
            assert row[f"{mode}_us_per_tick"] > 0 and row[f"{mode}_over_ideal"] > 0
    table = sensing_cost.format_sensing({"sensing_cost": {"fwd_car": out}})
    assert table.count("| fwd_car | guiding-parallel |") == 2


@pytest.mark.parametrize("argv,message", [(["--vehicles", "bus"], "valid: unicycle"),
                                          (["--repeats", "0"], "at least 1")])
def test_sensing_cost_command_rejects_bad_input_in_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        sensing_cost.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("vehicle", ["unicycle", "fire_truck"])
def test_env_overhead_bench_times_the_same_physics_bare_and_through_the_env(vehicle):
    """experiments/bench/env_overhead.py (docs/vehicles.md): the bare loop replays the environment's
    own controls segment by segment from the recorded starts and ends in the environment's final
    state exactly; all figures are positive and consistent with each other."""
    out = env_overhead.bench_vehicle(vehicle, seconds=0.0, pattern="parking", segment=50)
    assert out["same_physics"] is True
    assert out["control_ticks"] == 1000 and out["n_sub_steps"] == 5 and out["rounds"] == 5
    assert out["env_physics_steps_per_s"] == pytest.approx(5 * out["env_control_steps_per_s"])
    assert out["overhead_ratio"] == pytest.approx(
        out["env_us_per_tick"] / out["bare_us_per_tick"])
    assert all(out[k] > 0 for k in ("bare_steps_per_s", "block_steps_per_s", "paired_ratio"))


def test_env_overhead_bench_names_the_valid_patterns():
    with pytest.raises(ValueError, match="figure_eight"):
        env_overhead.bench_vehicle("unicycle", seconds=0.0, pattern="slalom")


def test_config_rejects_unknown_vehicles_naming_the_valid_ones():
    with pytest.raises(ValueError, match="unicycle, fwd_car, trailer_robot, fire_truck"):
        BenchConfig(vehicles=("tricycle",)).check()


def test_bench_subcommand_is_registered():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    suite.add_bench_parser(sub)
    args = parser.parse_args(["bench", "--json", "--quick", "--out", "x"])
    assert args.func is suite.cmd_bench and args.json and args.quick and args.out == "x"


@pytest.mark.slow
def test_tiny_bench_has_the_documented_structure(tmp_path):
    config = BenchConfig(vehicles=("unicycle",), speed_horizon=0.3, speed_repeats=1,
                               memory_seconds=0.5, memory_vehicles=("unicycle",),
                               ideal_seconds=0.01, cases="parallel", t_final=2.0, workers=1)
    results = suite.run_bench(config, quiet=True)
    text = json.dumps(results)  # JSON-ready
    assert "NaN" not in text
    assert SPEED_KEYS <= set(results["speed"]["unicycle"])
    names = [e.name for e in controllers.pairs() if e.system == "unicycle"]
    rows = results["comparison"]
    assert len(rows) == 2 * len(names)  # every registered controller, both backends
    assert {(r["controller"], r["env"]) for r in rows} == \
        {(n, e) for n in names for e in ("kinematic", "mujoco")}
    assert all(ROW_KEYS <= set(r) for r in rows)
    assert results["memory"]["unicycle"]["samples"] == 51  # 0.5 s at 10 ms, both ends
    assert results["ideal_runs_per_s"]["unicycle"]["runs"] >= 3
    costs = results["controller_cost"]
    assert {r["controller"] for r in costs} == {"interception", "guiding"}
    assert all(r["calls"] == 30 and r["median_us"] > 0 for r in costs)  # 0.3 s at 10 ms
    sensing = results["sensing_cost"]["unicycle"]
    assert sensing["own"]["fused_over_ideal"] > 0 and sensing["replayed"]["odometry_over_ideal"] > 0
    md = suite.format_markdown(results)
    assert "| vehicle | controller | ticks | bare mj_step steps/s" in md
    assert "| unicycle | interception | replayed |" in md
    assert "| unicycle | interception | 30 |" in md
    assert md.count("| unicycle | parallel |") == len(rows)


def test_format_comparison_marks_baselines():
    row = {"system": "unicycle", "case": "parallel", "controller": "polar", "family": "baseline",
           "env": "kinematic", "status": "converged", "final_error": 1e-7, "t_converged": 1.5,
           "path_length": 0.6, "lower_bound": 0.5, "path_ratio": 1.2, "cusps": 0,
           "wall_time": 0.1}
    line = comparison.format_comparison([row]).splitlines()[-1]
    assert line.startswith("| unicycle | parallel | polar (baseline) | kinematic | converged |")
    assert "| 1.20 |" in line
    summary = comparison.summarize([row, {**row, "status": "timeout", "path_ratio": 9.0}])
    assert summary[0]["converged"] == 1 and summary[0]["median_path_ratio"] == 1.2


def test_envs_make_gives_the_speed_benchmark_its_default_rates():
    env = envs.make("fwd_car", "mujoco")
    assert env.control_timestep == pytest.approx(0.01) and env.n_sub_steps == 5
    assert np.isclose(env.physics.model.opt.timestep, 0.002)
