"""The Gymnasium environments of the four MuJoCo vehicles (``envs.gym``): registration, the API
checker, seeded starts, episode ends, the goal-conditioned variant, rendering, and a thesis
controller parking through the Gymnasium API exactly as ``nhpark run`` parks it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import envs.gym as nh_gym  # noqa: E402
from controllers.policy import ControllerPolicy  # noqa: E402
from envs.vehicles import VEHICLES  # noqa: E402


def test_every_vehicle_has_both_ids():
    ids = set(gym.envs.registry)
    for v in VEHICLES:
        assert f"nhpark/Parking-{v}-v0" in ids and f"nhpark/ParkingGoal-{v}-v0" in ids


def test_make_by_id_needs_no_other_import(tmp_path):
    code = ("import gymnasium as gym; env = gym.make('envs.gym:nhpark/Parking-fwd_car-v0'); "
            "obs, info = env.reset(seed=0); print(obs.shape, info['status'])")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["(4,)", "running"]


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_check_env_passes(vehicle):
    for kind in ("Parking", "ParkingGoal"):
        env = gym.make(f"nhpark/{kind}-{vehicle}-v0")
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


def test_seeded_starts_are_reproducible_and_in_the_documented_region():
    env = gym.make("nhpark/Parking-fire_truck-v0").unwrapped
    sys_ = env.system
    ref = sys_.reference_point
    starts = []
    for seed in range(2000, 2008):
        a, _ = env.reset(seed=seed)
        b, _ = env.reset(seed=seed)
        assert np.array_equal(a, b)
        starts.append(a)
        # settling moves the vehicle by far less than a millimetre / milliradian
        assert np.all(np.abs(a[list(ref.position)]) <= 1.0 + 1e-3)
        assert abs(a[ref.heading]) <= np.pi / 4 + 1e-3
        for i in sys_.indices("trailer_heading"):
            assert abs(a[i] - a[ref.heading]) < 1e-3  # the trailer in line
        for i in (*sys_.indices("steering"), *sys_.indices("trailer_steering")):
            assert abs(a[i]) < 1e-3
    assert len({tuple(np.round(s, 9)) for s in starts}) == len(starts)


def test_a_time_limit_truncates():
    env = gym.make("nhpark/Parking-unicycle-v0", time_limit=0.05)
    env.reset(seed=2001)
    for k in range(1, 6):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        assert not terminated
        assert truncated == (k == 5)
    assert info["status"] == "timeout" and np.isclose(info["t"], 0.05)
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.unwrapped.step(np.zeros(2))


def test_leaving_the_workspace_terminates():
    env = gym.make("nhpark/Parking-fwd_car-v0", workspace=0.6)
    env.reset(options={"x0": [0.0, 0.0, 0.5, 0.0]})
    for _ in range(200):  # 1 m/s forward from 0.5 m off: 0.6 m away after 0.33 s at the soonest
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0]))
        if terminated:
            break
    assert terminated and not truncated and info["status"] == "left_domain"
    assert 0.6 < np.hypot(obs[1], obs[2]) < 0.62
    assert 0.33 <= info["t"] < 1.0  # no faster than commanded; the wheels spin up at first


def test_the_goal_variant_rewards_by_compute_reward():
    env = gym.make("nhpark/ParkingGoal-unicycle-v0")
    obs, _ = env.reset(seed=2002)
    assert np.array_equal(obs["desired_goal"], np.zeros(3))
    obs, reward, *_, info = env.step(np.array([0.5, 0.3]))
    assert np.array_equal(obs["observation"], obs["achieved_goal"])
    assert reward == pytest.approx(env.unwrapped.compute_reward(
        obs["achieved_goal"], obs["desired_goal"], info))
    assert reward == pytest.approx(-info["error"])
    batch = env.unwrapped.compute_reward(np.ones((5, 3)), np.zeros((5, 3)), {})
    assert batch.shape == (5,) and np.allclose(batch, -np.sqrt(3))


def test_bad_reset_options_and_actions_are_refused():
    env = gym.make("nhpark/Parking-unicycle-v0").unwrapped
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"start": 1})
    env.reset(seed=2003)
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.array([np.nan, 0.0]))


def test_rgb_array_frames():
    env = gym.make("nhpark/Parking-fwd_car-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=2004)
    try:
        frame = env.render()
    except RuntimeError as exc:  # no GL backend on this machine
        pytest.skip(str(exc))
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert np.ptp(frame.reshape(-1, 3), axis=0).max() > 50  # the car on the floor, not blank
    check_env(env.unwrapped)
    env.close()


def test_a_policy_action_is_the_callers_own_array():
    """A controller may share one read-only input among the commands of a step; the
    policy hands each action out as a fresh, writable array."""
    env = gym.make("nhpark/Parking-unicycle-v0", time_limit=1.0)
    policy = ControllerPolicy(env, "guiding")
    obs, info = env.reset(options={"x0": [0.0, 0.0, 0.0]})  # the set point: the done step
    policy.reset(obs, info)
    a, b = policy(obs, info), policy(obs, info)
    assert a.flags.writeable and b.flags.writeable and not np.shares_memory(a, b)
    a += 1.0  # the caller may change its action in place
    assert np.array_equal(policy(obs, info), b)
    env.close()


@pytest.mark.slow
def test_the_thesis_controller_parks_through_gymnasium_as_through_nhpark_run():
    from experiments import runner, scenarios

    scenario = scenarios.resolve("fwd_car", "parallel", controller="guiding-parallel",
                                 backend="mujoco", t_final=60.0)
    result = runner.execute(scenario)
    assert result.status == "converged", result.reason
    env = gym.make("nhpark/Parking-fwd_car-v0", time_limit=60.0)
    policy = ControllerPolicy(env, "guiding-parallel")
    obs, info = env.reset(options={"x0": list(scenario.x0)})
    policy.reset(obs, info)
    states = [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        states.append(obs)
        if terminated or truncated:
            break
    assert info["status"] == "converged" and info["is_success"] and terminated
    traj = result.trajectory
    # the same loop: the same ticks, the same measured states
    assert info["t"] == pytest.approx(traj.t[-1], abs=1e-9)
    assert len(states) == len(traj)
    np.testing.assert_allclose(np.array(states), traj.x, rtol=0, atol=1e-12)
    assert info["error"] == pytest.approx(result.metrics.final_error, abs=1e-12)
