"""MuJoCo vehicles (envs/physics.py, envs/vehicle_env.py, envs/vehicles/): API, limits,
determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from standins import Constant

from envs import vehicle_env
from envs.vehicles import VEHICLES
from envs.control import Command, ControllerFailure
from envs.trajectory import CONTROLLER_FAILURE, CONVERGED, NAN, SIMULATOR_INSTABILITY, TIMEOUT


@pytest.fixture(scope="module")
def envs_by_name():
    return {name: vehicle_env.make(name) for name in VEHICLES}


class _Random:
    """In-range random inputs, a new draw every 0.1 s, from an explicit seed."""

    def __init__(self, low, high, seed):
        self.low, self.high, self.seed = np.asarray(low), np.asarray(high), seed

    def reset(self, x0, t0=0.0):
        self.rng = np.random.default_rng(self.seed)
        self.k = -1

    def __call__(self, t, x):
        k = int(t / 0.1 + 1e-9)
        if k != self.k:
            self.k = k
            self.u = self.rng.uniform(0.5 * self.low, 0.5 * self.high)
        return Command(u=self.u.copy(), phase="random")


def test_unknown_vehicle_names_the_four():
    with pytest.raises(ValueError, match="unicycle, fwd_car, trailer_robot, fire_truck"):
        vehicle_env.make("brockett")
    import envs
    with pytest.raises(ValueError, match="fire_truck"):
        envs.make("brockett", backend="mujoco")


def test_unknown_option_names_the_valid_ones():
    with pytest.raises(TypeError, match="friction_scale"):
        vehicle_env.make("fwd_car", frictoin=0.5)


@pytest.mark.parametrize("name", VEHICLES)
def test_place_and_read_back_the_state(envs_by_name, name):
    """The state read from qpos after placing equals x0 (headings unwrapped, beyond pi)."""
    env = envs_by_name[name]
    sys = env.system
    x0 = {"unicycle": [3.5, 1.0, -2.0], "fwd_car": [0.4, 1.0, -2.0, -3.6],
          "trailer_robot": [1.0, -2.0, -0.5, 3.5, 3.0],
          "fire_truck": [0.3, -0.4, 1.0, -2.0, 0.5, 0.2]}[name]
    env.physics.place_state(np.array(x0))
    np.testing.assert_allclose(env.physics.state, x0, atol=1e-9)
    assert env.physics.state.shape == (sys.n,)


@pytest.mark.parametrize("name", VEHICLES)
def test_random_actions_two_seconds_no_warning_and_bit_identical(envs_by_name, name):
    env = envs_by_name[name]
    ctrl = _Random(env.physics.input_low, env.physics.input_high, seed=7)
    a = env.rollout(ctrl, np.zeros(env.system.n), 2.0, tol=-1.0)
    b = env.rollout(ctrl, np.zeros(env.system.n), 2.0, tol=-1.0)
    assert a.status == TIMEOUT, a.reason
    assert len(a) == 201 and a.t[-1] == pytest.approx(2.0)
    assert np.all(np.isfinite(a.x)) and np.all(np.isfinite(a.channels["slip"]))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.channels["body_pos"], b.channels["body_pos"])
    # the vehicle really moved, on its wheels
    assert np.ptp(a.channels["body_pos"][:, 0, :2], axis=0).max() > 0.05
    nw = len(env.vehicle.wheels)
    assert a.channels["slip"].shape == (201, nw, 2)
    assert a.channels["contact_force"].shape == (201, nw)
    assert a.channels["body_quat"].shape == (201, len(env.vehicle.pose_bodies), 4)
    # at rest (t = 0, after settling) the wheels carry the weight, less the caster's share
    # (the unicycle's ball caster: 1/6 of the chassis plus the ball, from the MJCF)
    weight = env.physics.model.ptr.body_subtreemass[1] * 9.81
    share = 1.0 - (12.0 / 6 + 0.2) / 13.8 if name == "unicycle" else 1.0
    assert a.channels["contact_force"][0].sum() == pytest.approx(share * weight, rel=0.02)


@pytest.mark.parametrize("name", VEHICLES)
def test_a_control_tick_is_n_sub_steps_of_mj_step_and_measures_the_end_state(envs_by_name, name):
    """The environment's split stepping (mj_step2, mj_step, mj_step1) steps the physics of
    plain mj_step bit for bit, and what it measures (body poses, velocity sensors) is the
    end state of the tick, as a fresh mj_forward there computes it."""
    env = envs_by_name[name]
    phys = env.physics
    m, d = phys.model.ptr, phys.data.ptr
    rng = np.random.default_rng(3)
    actions = rng.uniform(0.5 * phys.input_low, 0.5 * phys.input_high, size=(60, env.system.m))
    controls = []
    plain_step = phys.step

    def recording_step(nstep=1):
        controls.append((d.ctrl.copy(), d.act.copy()))
        plain_step(nstep)

    x0 = np.zeros(env.system.n)
    env.reset(x0)
    phys.step = recording_step
    try:
        for a in actions:
            env.environment.step(a)
    finally:
        del phys.step
    end_qpos, end_qvel = d.qpos.copy(), d.qvel.copy()
    end_xpos, end_sensors = d.xpos.copy(), d.sensordata.copy()
    end_slip = phys.slip
    fresh = mujoco.MjData(m)
    mujoco.mj_copyData(fresh, m, d)
    mujoco.mj_forward(m, fresh)
    assert np.array_equal(fresh.xpos, end_xpos)
    velocity = np.concatenate([phys._slip_along_idx, phys._slip_across_idx, phys._spin_idx])
    assert np.array_equal(fresh.sensordata[velocity], end_sensors[velocity])
    # the same physics, replayed with plain mj_step from the same start
    env.reset(x0)
    for c, a in controls:
        d.ctrl[:] = c
        d.act[:] = a
        mujoco.mj_step(m, d, env.n_sub_steps)
    assert len(controls) == 60
    assert d.qpos.tobytes() == end_qpos.tobytes() and d.qvel.tobytes() == end_qvel.tobytes()
    assert np.all(np.isfinite(end_slip))


def test_a_blow_up_ends_the_run_as_a_simulator_instability(envs_by_name):
    """A state MuJoCo rejects (here a NaN velocity written into the data mid-run) ends a
    rollout with status simulator_instability naming the warning, and makes
    environment.step raise dm_control's PhysicsError."""
    from dm_control.rl import control

    env = envs_by_name["unicycle"]

    class Sabotage(Constant):
        def __call__(self, t, x):
            if t >= 0.5 - 1e-9:
                env.physics.data.qvel[0] = math.nan
            return super().__call__(t, x)

    traj = env.rollout(Sabotage([0.0, 0.5]), np.zeros(3), 2.0, tol=-1.0)
    assert traj.status == SIMULATOR_INSTABILITY
    assert "BADQACC" in traj.reason or "BADQVEL" in traj.reason or "BADQPOS" in traj.reason
    assert "t = 0.500" in traj.reason
    assert traj.t[-1] == pytest.approx(0.5) and np.all(np.isfinite(traj.x))
    env.reset(np.zeros(3))
    env.physics.data.qvel[0] = math.nan
    with pytest.raises(control.PhysicsError, match="Warning"):
        env.environment.step(np.array([0.0, 0.5]))


def test_out_of_range_action_is_clipped_and_reported(envs_by_name):
    env = envs_by_name["fwd_car"]
    env.reset(np.zeros(4))
    ts = env.environment.step(np.array([0.0, 9.0]))  # 9 m/s > 2 m/s
    assert ts.observation["action_clipped"][0] == 1.0
    assert ts.observation["action_applied"].tolist() == [0.0, 2.0]
    ts = env.environment.step(np.array([0.0, 1.0]))
    assert ts.observation["action_clipped"][0] == 0.0


def test_steering_target_stops_at_the_limit(envs_by_name):
    env = envs_by_name["fwd_car"]
    env.reset(np.array([0.95, 0.0, 0.0, 0.0]))
    ts = env.environment.step(np.array([4.0, 0.0]))  # would reach 0.99: allowed
    assert ts.observation["action_clipped"][0] == 0.0
    ts = env.environment.step(np.array([4.0, 0.0]))  # would pass 1.0: clipped to reach it
    assert ts.observation["action_clipped"][0] == 1.0
    assert ts.observation["action_applied"][0] == pytest.approx((1.0 - 0.99) / 0.01)
    for _ in range(20):
        ts = env.environment.step(np.array([4.0, 0.0]))
    assert env.physics.steer_target[0] == 1.0
    assert ts.observation["state"][0] == pytest.approx(1.0, abs=2e-3)


def test_nan_action_is_rejected(envs_by_name):
    env = envs_by_name["unicycle"]
    env.reset(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        env.environment.step(np.array([math.nan, 0.0]))
    traj = env.rollout(Constant([math.nan, 0.0]), np.zeros(3), 1.0)
    assert traj.status == NAN and "not a finite" in traj.reason


def test_start_beyond_the_steering_limit_is_an_error(envs_by_name):
    with pytest.raises(ValueError, match="steering limit"):
        envs_by_name["fwd_car"].rollout(Constant([0.0, 0.0]), [1.2, 0.0, 0.0, 0.0], 1.0)


def test_convergence_needs_the_hold_time(envs_by_name):
    env = envs_by_name["unicycle"]
    traj = env.rollout(Constant([0.0, 0.0]), np.zeros(3), 5.0, tol=1e-3)
    assert traj.status == CONVERGED
    assert traj.t[-1] == pytest.approx(env.convergence_hold, abs=1e-9)
    assert "V" in traj.diagnostics and traj.phase[0] == "const"


def test_controller_failure_ends_the_run(envs_by_name):
    class Failing(Constant):
        def __call__(self, t, x):
            if t > 0.05:
                raise ControllerFailure("no more cycles")
            return super().__call__(t, x)

    traj = envs_by_name["unicycle"].rollout(Failing([0.0, 0.5]), np.zeros(3), 1.0)
    assert traj.status == CONTROLLER_FAILURE and traj.reason == "no more cycles"
    assert len(traj) == 7  # t = 0 .. 0.05 commanded, plus the state reached at 0.06


def test_unicycle_turns_in_place_by_its_wheel_speeds(envs_by_name):
    """u = (1 rad/s, 0): the heading grows by 1 rad per second, the centre stays put."""
    traj = envs_by_name["unicycle"].drive(lambda t: [1.0, 0.0], np.zeros(3), 1.0)
    assert traj.x[-1, 0] == pytest.approx(1.0, abs=0.02)
    assert np.hypot(*traj.x[-1, 1:]) < 0.005


def test_model_options_change_the_model():
    env = vehicle_env.make("fwd_car", friction_scale=0.5, mass_scale=2.0,
                       wheel_friction={"rear_left": 0.3}, drive_gain_scale=0.5)
    m = env.physics.model.ptr
    assert m.geom_friction[m.geom("front_left_collision").id, 0] == pytest.approx(0.5)
    assert m.geom_friction[m.geom("rear_left_collision").id, 0] == pytest.approx(0.3)
    assert m.body_subtreemass[1] == pytest.approx(94.0)
    assert m.actuator_gainprm[m.actuator("front_left_drive_servo").id, 0] == pytest.approx(225)
    with pytest.raises(ValueError, match="wheels: front_left"):
        vehicle_env.make("fwd_car", wheel_friction={"spare": 1.0})
    with pytest.raises(ValueError, match="discrete"):
        vehicle_env.make("fwd_car", integrator="verlet")


def test_control_timestep_must_be_a_multiple_of_the_timestep():
    env = vehicle_env.make("unicycle", control_timestep=0.02, timestep=0.001)
    assert env.n_sub_steps == 20
    with pytest.raises(ValueError, match="multiple"):
        vehicle_env.make("unicycle", control_timestep=0.005, timestep=0.002)


def test_each_vehicle_steers_the_states_its_model_calls_steering():
    """The virtual steering angles a vehicle's servos drive are its model's steering states
    (roles ``steering`` and ``trailer_steering``), and its registry key is its model."""
    from envs import systems

    for name, cls in VEHICLES.items():
        sys = systems.get(cls.system_name)
        assert name == cls.system_name
        assert sorted(cls.steer_states) == sorted(
            sys.indices("steering") + sys.indices("trailer_steering")), name
        assert (cls.wheelbase is None) == (not cls.steer_joints), name
        assert 0 <= cls.speed_input < sys.m, name


@pytest.mark.parametrize("budget", [64, vehicle_env.SAMPLE_BUDGET])
def test_every_kept_sample_holds_the_body_poses_and_sensors_of_its_tick(budget, monkeypatch):
    """The samples' pose rows (written in place, grown and thinned with the samples) and
    their sensor values are those of the tick they belong to, bit for bit: 6 s of fwd_car
    driving (600 ticks, a phase change every second), kept whole and thinned to 64."""
    monkeypatch.setattr(vehicle_env._Samples.__init__, "__defaults__", (budget,))
    env = vehicle_env.make("fwd_car")
    phys = env.physics
    seen = {}

    def watch(t, x, u, phase):  # called after the tick's sample, before its physics steps
        seen[t] = (phys._d.xpos[phys._pose_ids], phys._d.xquat[phys._pose_ids],
                   phys.slip.copy(), phys.contact_force)

    def make(k, t, x):
        return Command(u=np.array([0.3 if int(t) % 2 else -0.3, 0.4]), phase=str(int(t)))

    from standins import Scripted

    traj = env.rollout(Scripted(make), np.zeros(4), 6.0, tol=-1.0, monitor=watch)
    assert traj.status == TIMEOUT
    assert (len(traj) <= 64) == (budget == 64) and len(traj) >= 32
    pos, quat = traj.channels["body_pos"], traj.channels["body_quat"]
    for i, t in enumerate(traj.t[:-1]):  # the last sample is the end state, after the loop
        p, q, slip, force = seen[float(t)]
        assert pos[i].tobytes() == p.tobytes() and quat[i].tobytes() == q.tobytes(), t
        assert traj.channels["slip"][i].tobytes() == slip.tobytes(), t
        assert traj.channels["contact_force"][i].tobytes() == force.tobytes(), t
    d = phys._d
    assert pos[-1].tobytes() == d.xpos[phys._pose_ids].tobytes()
    assert quat[-1].tobytes() == d.xquat[phys._pose_ids].tobytes()
