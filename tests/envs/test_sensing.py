"""Sensing on the MuJoCo vehicles: what the controller sees is an estimate, the truth is what
is judged, and the extended Kalman filter is consistent with the errors it makes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

import controllers
import envs
from envs.sensing import (SLIP_STATES_OFF, Estimator, SensorModel, estimation_errors,
                          make_estimator, odometry_wheels_driven)
from experiments import runner, scenarios


def _park(system: str, controller: str, sensing: str, seed: int = 0, t_final: float = 60.0,
          tol: float = 0.02, **sensors):
    env = envs.make(system, "mujoco", sensing=sensing, sensing_seed=seed,
                    sensors=sensors or None)
    ctrl = controllers.make(env, controller)
    return env, env.rollout(ctrl, scenarios.parking_cases(system)["parallel"], t_final, tol=tol)


def _pose_errors(env, tr) -> np.ndarray:
    ref = env.system.reference_point
    idx = [ref.position[0], ref.position[1], ref.heading]
    e = tr.channels["estimate"][:, idx] - tr.x[:, idx]
    e[:, 2] = np.remainder(e[:, 2] + math.pi, 2 * math.pi) - math.pi
    return e


def test_ideal_sensing_is_the_default_and_adds_nothing():
    env, tr = _park("unicycle", "guiding", "ideal", t_final=3.0)
    plain = envs.make("unicycle", "mujoco")
    tr0 = plain.rollout(controllers.make(plain, "guiding"),
                        scenarios.parking_cases("unicycle")["parallel"], 3.0, tol=0.02)
    np.testing.assert_array_equal(tr.x, tr0.x)
    assert "estimate" not in tr.channels and "sensing" not in tr.meta


@pytest.mark.parametrize("system,controller", [("unicycle", "guiding"),
                                               ("fwd_car", "guiding-parallel")])
def test_odometry_without_noise_is_dead_reckoning_of_the_rolling_wheels(system, controller):
    """With a perfect gyro and fine encoders, dead reckoning from the root axle's wheels
    follows the true pose to the wheels' slip (sub-millimetre on these vehicles)."""
    env, tr = _park(system, controller, "odometry", t_final=20.0, gyro_arw=0.0, gyro_bias=0.0,
                    wheel_counts=2 ** 20)
    e = _pose_errors(env, tr)
    assert np.abs(e[:, :2]).max() < 2e-3
    assert np.abs(e[:, 2]).max() < 1e-9  # the heading is the integrated true heading change


def test_odometry_drifts_with_the_gyro_bias():
    """A constant bias b turns into a heading error b t: dead reckoning drifts without bound."""
    env, tr = _park("unicycle", "guiding", "odometry", t_final=10.0, tol=-1.0,
                    gyro_arw=0.0, gyro_bias=0.01, wheel_counts=2 ** 20)
    bias = tr.meta["sensing"]["gyro_bias"]
    e = _pose_errors(env, tr)
    np.testing.assert_allclose(e[:, 2], bias * (tr.t - tr.t[0]), atol=1e-6)


def test_controller_sees_the_estimate_and_convergence_uses_the_truth():
    env, tr = _park("unicycle", "guiding", "fused", seed=1)
    assert tr.status == "converged"
    assert np.linalg.norm(tr.x[-1]) <= 0.02
    assert not np.array_equal(tr.channels["estimate"], tr.x)
    assert tr.meta["sensing"]["fixes_used"] > 0


SLIP_ON = {name: getattr(SensorModel(), name) for name in SLIP_STATES_OFF}
"""The slip states as on a vehicle whose odometry wheels are driven (the defaults)."""


def test_the_slip_states_are_on_where_the_odometry_wheels_are_driven():
    """The unicycle and the fire truck count their travel on the wheels that drive them, which
    slip; the car and the trailer robot on rolling rear wheels. A sensor model that sets the
    slip parameters keeps them on any vehicle."""
    for name, driven in (("unicycle", True), ("fire_truck", True), ("fwd_car", False),
                         ("trailer_robot", False)):
        env = envs.make(name, "mujoco", sensing="fused")
        assert odometry_wheels_driven(env.vehicle) is driven
        sensors = env.estimator.sensors
        expected = SLIP_ON if driven else SLIP_STATES_OFF
        assert {k: getattr(sensors, k) for k in SLIP_STATES_OFF} == expected
    env = envs.make("fwd_car", "mujoco", sensing="fused", sensors={"side_slip": 0.03})
    assert env.estimator.sensors.side_slip == 0.03 and env.estimator.sensors.slip_ratio == 0.0


def _nees_runs(system: str, controller: str, M: int, **sensors) -> tuple[np.ndarray, list]:
    """Per-tick NEES of the pose over ``M`` nominal runs (sensing seeds 0..M-1) and the
    runs' mean normalised innovations."""
    runs, nis = [], []
    for seed in range(M):
        env, tr = _park(system, controller, "fused", seed=seed, t_final=20.0, tol=-1.0,
                        **sensors)
        e = _pose_errors(env, tr)
        P = tr.channels["estimate_covariance"]
        runs.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e))
        nis.append(tr.meta["sensing"]["nis_mean"])
    return np.asarray(runs), nis


@pytest.mark.slow
@pytest.mark.parametrize("system,controller", [("unicycle", "guiding"),
                                               ("fwd_car", "guiding-parallel")])
def test_fused_estimate_is_consistent(system, controller):
    """Normalised estimation error squared (NEES) of the pose over M = 10 nominal runs
    (Bar-Shalom, Li and Kirubarajan 2001, ch. 5.4), the filter's slip states held at zero
    (``SLIP_STATES_OFF``, the nominal world's model): its Monte-Carlo mean, averaged over the
    run, lies in the two-sided 95 % chi-square band ``[chi2_{3M}(0.025), chi2_{3M}(0.975)] / M``,
    and so does the mean at 90 % of the ticks or more (95 % expected for a consistent filter;
    the ticks of one set of runs are strongly correlated, so the fraction varies from set to
    set, docs/sensing.md); the fixes' normalised innovations average 3 within their band.

    With the slip states on (the unicycle's default: its odometry wheels drive it) the filter
    allows for a slip the nominal world does not have, so it may be conservative there, never
    overconfident: the mean and 95 % of the ticks are below the band's upper end."""
    M = 10
    runs, nis = _nees_runs(system, controller, M, **SLIP_STATES_OFF)
    nees = np.mean(runs, axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 3 * M) / M
    assert lo <= np.mean(nees) <= hi
    assert np.mean((nees >= lo) & (nees <= hi)) >= 0.90
    n_fixes = M * 99  # 5 Hz over 20 s, less the fix still in flight
    lo_nis, hi_nis = chi2.ppf([0.025, 0.975], 3 * n_fixes) / n_fixes
    assert lo_nis <= np.mean(nis) <= hi_nis
    nees = np.mean(_nees_runs(system, controller, M, **SLIP_ON)[0], axis=0)
    assert np.mean(nees) <= hi
    assert np.mean(nees <= hi) >= 0.95


def _slipping_drive(k: float, beta: float, seconds: float, **sensors):
    """A straight drive at 0.3 m/s on the encoders of an estimator without physics, the
    travel ``(1 + k)`` times the encoders' distance along the heading and ``beta`` times it
    across: the estimator and the true position at the end."""
    est, q = _still_estimator("fused", wheel_counts=2 ** 20, **{**SLIP_ON, **sensors})
    a, b = est.wheel_qadr
    r = est.wheel_radius[0]
    x = y = 0.0
    d = 0.003
    for _ in range(round(seconds / 0.01)):
        q[a] += d / r
        q[b] += d / r
        x, y = x + (1.0 + k) * d, y + beta * d
        est.update(q, x, y, 0.0)
    return est, np.array([x, y])


def test_the_slip_states_learn_a_persistent_slip_from_the_fixes():
    """Driven wheels that slip count more than the vehicle travels (k = -4 %) while it creeps
    sideways (beta = 1 % of the travel): over 20 s of driving (6 m) the fixes teach the filter
    both, within three of its standard deviations, and the pose stays within three standard
    deviations of the truth. Held at zero (the white travel noise alone), the same filter is
    sure of a pose it has left: its error is many of its standard deviations."""
    k, beta = -0.04, 0.01
    est, truth = _slipping_drive(k, beta, 20.0)
    s, P = est.s, est.P
    assert abs(s[4] - k) <= 3.0 * math.sqrt(P[4, 4]) and abs(s[4] - k) < 0.01
    assert abs(s[5] - beta) <= 3.0 * math.sqrt(P[5, 5]) and abs(s[5] - beta) < 0.005
    e = s[:2] - truth
    assert float(e @ np.linalg.solve(P[:2, :2], e)) <= chi2.ppf(0.997, 2)
    off, truth = _slipping_drive(k, beta, 20.0, **SLIP_STATES_OFF)
    e = off.s[:2] - truth
    assert float(e @ np.linalg.solve(off.P[:2, :2], e)) > 5.0 * chi2.ppf(0.997, 2)


def test_outlier_fixes_are_gated():
    """Fixes displaced by 1 m fail the chi-square gate and never reach the estimate."""
    env, tr = _park("unicycle", "guiding", "fused", seed=2, t_final=10.0, tol=-1.0,
                    outlier_probability=0.3)
    s = tr.meta["sensing"]
    assert s["fixes_rejected"] >= 10
    assert np.abs(_pose_errors(env, tr)[:, :2]).max() < 0.1


def test_a_late_fix_gives_the_estimate_an_immediate_fix_would():
    """A fix of the pose at t_f that arrives at t_f + latency updates the estimate stored for
    t_f and predicts the ticks since again: once it has arrived, the estimate is the one a
    filter without latency had at the same tick (same fixes, same odometry)."""
    env = envs.make("unicycle", "mujoco")
    sensors = {"fix_period": 0.1, "gyro_arw": 1e-3}
    late = make_estimator("fused", env.vehicle, env.physics.model.ptr, 0.01,
                          {**sensors, "fix_latency": 0.05}, seed=7)
    now = make_estimator("fused", env.vehicle, env.physics.model.ptr, 0.01,
                         {**sensors, "fix_latency": 0.0}, seed=7)
    q = [0.0] * env.physics.model.nq
    for est in (late, now):
        est.reset(q, 0.0, 0.0, 0.0)
    a, b = late.wheel_qadr
    r = late.wheel_radius[0]
    x = y = yaw = 0.0
    for k in range(1, 16):  # an arc: the left wheel faster than the right
        q[a] += 0.12
        q[b] += 0.08
        yaw += 0.02
        x += 0.1 * r * math.cos(yaw)
        y += 0.1 * r * math.sin(yaw)
        for est in (late, now):
            est.update(q, x, y, yaw)
        if k == 14:  # the fix of t = 0.10 is still on its way
            assert late.fixes_used == 0 and now.fixes_used == 1
            assert not np.allclose(late.s, now.s, atol=1e-9)
    assert late.fixes_used == now.fixes_used == 1
    np.testing.assert_allclose(late.s, now.s, atol=1e-12)
    np.testing.assert_allclose(late.P, now.P, atol=1e-15)


def test_bad_sensing_input_names_the_choices():
    with pytest.raises(ValueError, match="valid: ideal, odometry, fused"):
        envs.make("unicycle", "mujoco", sensing="gps")
    with pytest.raises(ValueError, match="unknown sensor parameter.*valid: wheel_counts"):
        envs.make("unicycle", "mujoco", sensing="fused", sensors={"lidar": 1})
    with pytest.raises(ValueError, match="fix_period must be > 0"):
        SensorModel(fix_period=0.0)
    with pytest.raises(ValueError, match="gyro_arw must be a finite number"):
        SensorModel(gyro_arw=float("nan"))
    with pytest.raises(scenarios.ScenarioError, match="needs the mujoco env"):
        scenarios.resolve("unicycle", "parallel", backend_options={"sensing": "fused"})


def test_run_summary_reports_the_estimate(tmp_path):
    scenario = scenarios.resolve("unicycle", "parallel", backend="mujoco", t_final=5.0,
                                 backend_options={"sensing": "fused", "sensing_seed": 4})
    result = runner.execute(scenario, record=tmp_path / "fused.rrd")
    s = result.summary()["sensing"]
    assert s["mode"] == "fused" and s["seed"] == 4
    errors = estimation_errors(result.trajectory, env_system("unicycle"))
    assert s["position_error_max"] == errors["position_error_max"] > 0
    # the recording draws the estimate next to the truth, with its covariance ellipse
    from exp_helpers import read_entity

    _, steps, points = read_entity(tmp_path / "fused.rrd", "/top/plane/estimate",
                                   "Points2D:positions")
    assert list(steps) == list(range(len(result.trajectory)))
    np.testing.assert_allclose([p[0] for p in points],
                               result.trajectory.channels["estimate"][:, 1:3], atol=1e-6)
    _, ellipse_steps, _ = read_entity(tmp_path / "fused.rrd", "/top/plane/estimate_ellipse",
                                      "LineStrips2D:strips")
    assert len(ellipse_steps) == len(range(0, len(result.trajectory), 10))


def env_system(name):
    from envs import systems

    return systems.get(name)


def test_the_recorded_channels_are_what_the_estimator_holds():
    """The samples keep the estimate's whole covariance and take its pose block when they are
    stacked: the last sample's channels are the estimator's state and pose covariance at the
    end, exactly."""
    env, tr = _park("trailer_robot", "guiding", "fused", seed=3, t_final=2.0, tol=-1.0)
    est = env.estimator
    assert tr.channels["estimate_covariance"].shape == (len(tr), 3, 3)
    assert tr.channels["estimate_covariance"][-1].ravel().tolist() == list(est.pose_covariance)
    qpos = env.physics._qpos.tolist()
    assert tr.channels["estimate"][-1].tolist() == est.state(env.vehicle, qpos)
    np.testing.assert_array_equal(est.P[:3, :3], tr.channels["estimate_covariance"][-1])


def test_estimator_rejects_a_latency_off_the_tick():
    with pytest.raises(ValueError, match="multiple of the control tick"):
        Estimator("fused", SensorModel(fix_latency=0.015), 0.01, (0, 1), (0.1, 0.1), ())


def _still_estimator(mode: str, **sensors):
    """A fwd_car estimator without gyro noise or bias, started at the origin."""
    from experiments.bench.sensing_fingerprint import still_estimator

    return still_estimator(mode, **sensors)


def test_a_wheel_spinning_off_the_ground_is_not_travel():
    """A rigid axle's wheels differ by the turn (d1 - d0 = track g). A rear wheel that lost
    the ground (uneven ground under a rigid four-wheeled chassis) spins on by its inertia
    while the car stands: the mean of the two encoders would move the estimate by half the
    spinning wheel's travel; checked against the gyro, the still wheel is taken."""
    est, q = _still_estimator("odometry")
    a, _ = est.wheel_qadr
    for _ in range(100):  # 1 s of a wheel spinning at 15 rad/s, the car at rest
        q[a] += 0.15
        est.update(q, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(est.s[:3], 0.0, atol=1e-12)
    off, q = _still_estimator("odometry", wheel_consistency=0.0)
    for _ in range(100):
        q[a] += 0.15
        off.update(q, 0.0, 0.0, 0.0)
    r = off.wheel_radius[0]
    assert off.s[0] == pytest.approx(0.5 * r * 15.0, rel=1e-3)  # the check off: 1.1 m


def test_both_wheels_on_an_arc_are_the_usual_odometry():
    """Wheels that agree with the gyro give the mean travel: the arc's closed form."""
    est, q = _still_estimator("odometry", wheel_counts=2 ** 20)
    a, b = est.wheel_qadr
    r, track = est.wheel_radius[0], est.track
    x = y = yaw = 0.0
    dyaw, d = 0.004, 0.003  # per tick: 0.4 rad/s, 0.3 m/s (turning left: the right wheel faster)
    for _ in range(200):
        q[a] += (d - 0.5 * track * dyaw) / r
        q[b] += (d + 0.5 * track * dyaw) / r
        m = yaw + 0.5 * dyaw
        x, y, yaw = x + d * math.cos(m), y + d * math.sin(m), yaw + dyaw
        est.update(q, x, y, yaw)
    np.testing.assert_allclose(est.s[:3], [x, y, yaw], atol=2e-4)


def test_a_lost_estimate_relocks_on_the_fixes():
    """The vehicle slides 0.5 m without its wheels turning (a push, ice): every later fix
    fails the chi-square gate of a filter that trusts its odometry. After relock_after
    failures in a row the pose restarts from a fix and follows the fixes again; without the
    relock the estimate stays 0.5 m off for good."""
    for relock, within in ((5, 0.1), (0, None)):
        est, q = _still_estimator("fused", relock_after=relock)
        for _ in range(300):  # 3 s, 14 fixes after the first arrives
            est.update(q, 0.5, 0.0, 0.0)
        error = abs(est.s[0] - 0.5)
        if within is None:
            assert est.fixes_used == 0 and error > 0.45
        else:
            assert est.relocks == 1 and est.fixes_used >= 5 and error < within


@pytest.mark.slow
def test_car_parks_with_fused_sensing_on_an_ice_sheet_edge():
    """The 1 mm ice sheet of a perturbation draw (tuning seed 1000, run 0 of family all)
    under the car's left wheels at the goal: the rigid car rests on three wheels and its right
    rear wheel spins off the ground. Read as travel it left the estimate at the goal while
    the car reversed 0.45 m, and the filter then rejected every fix; with the wheels checked
    against the gyro the car parks on the truth."""
    env = envs.make("fwd_car", "mujoco", sensing="fused", sensing_seed=176627207,
                    ice_x=-0.1723, ice_y=0.6886, ice_length=1.5, ice_width=1.5,
                    ice_friction=0.5)
    tr = env.rollout(controllers.make(env, "guiding-parallel"),
                     scenarios.parking_cases("fwd_car")["parallel"], 120.0, tol=0.02)
    assert tr.status == "converged"
    assert np.linalg.norm(tr.x[-1]) <= 0.02
    assert np.abs(_pose_errors(env, tr)[-1, :2]).max() < 0.02

@pytest.mark.slow
def test_the_committed_parking_table_regenerates():
    """docs/sensing.md's "Parking with estimated state" is what ``python -m
    experiments.tables.sensing`` prints today."""
    from pathlib import Path

    from tables import assert_same_table

    from experiments.tables.sensing import markdown, rows

    lines = (Path(__file__).resolve().parents[2] / "docs" / "sensing.md").read_text().splitlines()
    start = next(k for k, line in enumerate(lines)
                 if line.startswith("| vehicle | controller | sensing |"))
    end = next(k for k in range(start, len(lines)) if not lines[k].startswith("|"))
    assert_same_table(markdown(rows()), "\n".join(lines[start:end]), floor=0.0)
