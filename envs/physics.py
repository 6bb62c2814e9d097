"""MuJoCo vehicles as dm_control environments driven by the thesis' kinematic inputs.

What every vehicle shares lives here: the dm_control ``Physics`` (action mapping and
measurement, :class:`VehiclePhysics`), the ``Task`` (:class:`VehicleTask`) and the
``Environment`` (:class:`VehicleEnvironment`). The compilation of a vehicle's scene with option
changes (:func:`load_model`) is ``envs.model``. The geometry of each vehicle (how its kinematic
state is read from the simulation and how its inputs become wheel and steering commands) lives
in ``envs/vehicles/``; the closed loop the runner drives is ``envs.vehicle_env.VehicleEnv``.

Use::

    import envs
    env = envs.make("fwd_car", "mujoco", control_timestep=0.01, friction_scale=0.8)
    traj = env.rollout(controller, x0, t_final=20.0, tol=0.02)       # closed loop
    traj = env.drive(lambda t: [0.0, 1.0], x0, duration=10.0)         # open loop
    timestep = env.environment.reset(); env.environment.step(action)  # plain dm_control

Actuation (velocity level). The action is the input vector of the thesis model. Every wheel
or steering joint has a pair of actuators fed the same joint rate: an integrated-velocity servo
(its activation integrates the rate into a target angle) and a velocity servo (the rate as
feedforward), so the joint follows the integral of the commanded rate without lag. Virtual
steering rates are integrated to virtual steering targets at the control rate; at every control
tick each steering joint's target is reset to the exact Ackermann angle of the current virtual
target and ramps linearly to that of the next one. Wheel rates are the kinematic model's rolling
speeds (trapezoidal over the tick) divided by the wheel radius.

Action bounds (physical limits of the actuators) are enforced by *clipping and reporting*: an
out-of-range component is clipped to its bound, the observation ``action_clipped`` is 1 and the
rollout records the applied input and an ``action_clipped`` channel. A virtual steering target
stops at the steering limit (the rate is clipped so that the target stays in range, also
reported). A NaN or infinite action is *rejected*: ``ValueError`` from ``step``, status ``nan``
in a rollout. A start outside the physical limits (steering beyond its limit) is a
``ValueError``.

Observation (after each control tick, at the end of the tick): ``state`` — the kinematic state
read from ``qpos`` (exact end-of-step values); ``slip`` — for each wheel, the velocity of the
wheel's material point at its contact, along and across the wheel (m/s), from velocity sensors
of the end state; ``contact_force`` — each wheel's normal contact force (N) during the last
physics step (touch sensors); ``action_applied``, ``action_clipped``. A plain ``mj_step`` leaves
``xpos``/``xmat`` and the velocity sensors at the *start* of its last step; the environment
steps the way dm_control does by default (``legacy_step=True``, see ``VehiclePhysics.step``),
whose closing ``mj_step1`` brings them to the end state at no extra cost.

Headings are continuous (unwrapped): the root body's yaw is unwrapped from tick to tick
starting from the branch of ``x0``; trailer headings add the (continuous) hitch angle. This
matches the kinematic model, whose angles are real numbers and whose domain (e.g. the fire
truck's ``|theta0| < pi/2``) is stated on those real numbers.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from operator import itemgetter
from typing import Any

import mujoco  # its GL backend is chosen in envs/__init__.py
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
import dm_env
from dm_env import specs

from envs import systems
from envs.episodes import Episode, EpisodeRules, StartRegion
from envs.trajectory import SIMULATOR_INSTABILITY, TIMEOUT
from envs.vehicles import Vehicle

# The model compilation (envs.model), re-exported for users that load models from here.
from envs.model import ASSETS, MODEL_OPTIONS, MODEL_RANGES, load_model
from envs.terrain import Terrain

__all__ = ["ASSETS", "MODEL_OPTIONS", "MODEL_RANGES", "RUNNING", "VehicleEnvironment",
           "VehiclePhysics", "VehicleTask", "load_model"]

RUNNING = "running"
"""The status of an episode that goes on (``VehicleTask.status``)."""


_FLOAT = np.dtype(float)


_TWO_PI = 2.0 * math.pi


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion ``(w, x, y, z)`` of a pure rotation by ``yaw`` about z."""
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))



class VehiclePhysics(dm_mujoco.Physics):
    """dm_control ``Physics`` of one vehicle: binds the vehicle's names to MuJoCo indices and
    does the per-tick work (action mapping and measurement) with preallocated buffers."""

    def bind_vehicle(self, vehicle: Vehicle, control_timestep: float) -> None:
        m = self.model.ptr
        self.vehicle = vehicle
        self.control_timestep = control_timestep
        self.system = systems.get(vehicle.system_name)
        self.n, self.m = self.system.n, self.system.m
        self.input_low = np.array(vehicle.input_low, dtype=float)
        self.input_high = np.array(vehicle.input_high, dtype=float)
        root = m.body(vehicle.root_body)
        self._root_qadr = int(m.jnt_qposadr[root.jntadr[0]])
        self._pose_ids = np.array([m.body(b).id for b in vehicle.pose_bodies])

        def act(name: str) -> int:
            return m.actuator(name).id

        joints = (*vehicle.steer_joints, *vehicle.drive_joints)
        self._servo_ids = np.array([act(f"{j}_servo") for j in joints], dtype=int)
        self._rate_ids = np.array([act(f"{j}_rate") for j in joints], dtype=int)
        self._steer_act = np.array(
            [m.actuator_actadr[act(f"{j}_servo")] for j in vehicle.steer_joints], dtype=int)
        self._drive_act = np.array(
            [m.actuator_actadr[act(f"{j}_servo")] for j in vehicle.drive_joints], dtype=int)
        self._drive_qadr = np.array([vehicle.qadr[j] for j in vehicle.drive_joints], dtype=int)
        self._steer_qadr = np.array([vehicle.qadr[j] for j in vehicle.steer_joints], dtype=int)
        # Anti-windup: a drive target never leads its wheel by more than the angle at which the
        # servo spring alone reaches the joint's torque limit, so a saturated (or blocked) wheel
        # does not build up an error that it later "catches up" by overshooting.
        lead = []
        for j in vehicle.drive_joints:
            jid = m.joint(j).id
            limit = float(np.max(np.abs(m.jnt_actfrcrange[jid]))) if m.jnt_actfrclimited[jid] \
                else math.inf
            lead.append(limit / float(m.actuator_gainprm[act(f"{j}_servo"), 0]))
        self._max_lead = np.array(lead)

        def sensor(name: str) -> int:
            return int(m.sensor_adr[m.sensor(name).id])

        w = vehicle.wheels
        vel = np.array([sensor(f"{k}_contact_velocity") for k in w])
        self._slip_along_idx = vel
        self._slip_across_idx = vel + 1
        self._spin_idx = np.array([sensor(f"{k}_spin_rate") for k in w])
        self._load_idx = np.array([sensor(f"{k}_load") for k in w])
        self._radii = np.array([vehicle.radius[k] for k in w])
        nw = len(w)
        self._nw = nw
        # One gather per tick: [along velocity, spin rate, across velocity, load] per wheel.
        self._gather = np.concatenate([vel, self._spin_idx, vel + 1, self._load_idx])
        # slip (flattened (along, across) per wheel) = _slip_matrix @ gathered sensor values
        sm = np.zeros((2 * nw, 4 * nw))
        for k in range(nw):
            sm[2 * k, k] = 1.0
            sm[2 * k, nw + k] = -self._radii[k]
            sm[2 * k + 1, 2 * nw + k] = 1.0
        self._slip_matrix = sm
        self._g = np.zeros(4 * nw)
        self._force_slice = slice(3 * nw, 4 * nw)
        self._ctrl_perm = np.concatenate([self._servo_ids, self._rate_ids])
        # When the servo and rate actuators are all the actuators (every vehicle), the
        # commands go in with one slice assignment, in actuator order: entry ``i`` of ``ctrl``
        # is entry ``_ctrl_order[i]`` of (servo rates, feedforward rates).
        perm = self._ctrl_perm.tolist()
        self._ctrl_order = (itemgetter(*[perm.index(i) for i in range(m.nu)])
                            if sorted(perm) == list(range(m.nu)) and m.nu > 1 else None)
        self._steer_act_list = [int(i) for i in self._steer_act]
        self._drive_pairs = [(int(qa), int(aa), float(lim)) for qa, aa, lim in
                             zip(self._drive_qadr, self._drive_act, self._max_lead)]
        # Cached raw MjModel/MjData and views of their arrays (the buffers never move), so
        # the per-tick code does no wrapper or attribute lookups.
        self._m = m
        self._d = self.data.ptr
        self._qpos = self._d.qpos
        self._act = self._d.act
        self._ctrl = self._d.ctrl
        self._sensordata = self._d.sensordata
        self._warnings = self._d.warning.number
        self._split_step = m.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
        self._bounds = tuple((i, float(lo), float(hi)) for i, (lo, hi) in
                             enumerate(zip(self.input_low, self.input_high)))
        self._steer_pairs = tuple(enumerate(vehicle.steer_inputs))
        self._steering_limit = float(vehicle.steering_limit)
        self._joint_commands = vehicle.joint_commands
        self.steer_target = [0.0] * len(vehicle.steer_states)
        self.steer_slew_rate: float | None = None
        self.terrain = Terrain()
        self.state = np.zeros(self.n)
        # The same state and applied input as Python lists (the rollout's checks and samples
        # use them without converting numpy scalars back and forth).
        self._state_list = [0.0] * self.n
        self.action_applied = np.zeros(self.m)
        self._applied = [0.0] * self.m
        self.action_clipped = 0.0
        self._yaw = 0.0

    # -- state --------------------------------------------------------------------------------
    def place_state(self, x0: np.ndarray) -> None:
        """Put the vehicle at rest at ``x0`` (wheels touching the floor), targets at ``x0``."""
        v = self.vehicle
        x0 = self.system.check_state(x0, "x0")
        for i in v.steer_states:
            if abs(x0[i]) > v.steering_limit:
                raise ValueError(
                    f"{v.system_name}: x0 component {self.system.state_names[i]} = {x0[i]:.4g} "
                    f"is beyond the steering limit +-{v.steering_limit} rad of the MuJoCo vehicle")
        d = self.data.ptr
        m = self.model.ptr
        mujoco.mj_resetData(m, d)
        qpos = d.qpos
        px, py, yaw = v.place(qpos, x0)
        a = self._root_qadr
        qpos[a:a + 3] = (px, py, m.body_pos[m.body(v.root_body).id][2] + self._lift(px, py, yaw))
        qpos[a + 3:a + 7] = yaw_quaternion(yaw)
        self._yaw = yaw
        self.steer_target = [float(x0[i]) for i in v.steer_states]
        for k, j in enumerate(v.steer_joints):
            d.act[self._steer_act[k]] = qpos[v.qadr[j]]
        for k in range(len(self._drive_act)):
            d.act[self._drive_act[k]] = qpos[self._drive_qadr[k]]
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        self.measure()

    def _lift(self, px: float, py: float, yaw: float) -> float:
        """How far above the flat-ground height to place the root so that no wheel starts
        inside rough ground: the highest ground under a 3 x 3 m square around the root, plus
        2 mm (the settling step lets the vehicle down onto it)."""
        ground = self.terrain
        if ground.rough_rms <= 0:
            return 0.0
        pts = np.linspace(-1.5, 1.5, 13)
        return 0.002 + max(ground.ground_height(px + dx, py + dy) for dx in pts for dy in pts)

    def after_reset(self) -> None:
        """dm_control runs ``mj_forward`` with actuation disabled after a reset; here it runs
        with actuation, because the first ``mj_step2`` of :meth:`step` uses the actuator
        transmission of that forward pass (disabled, the first step would have no drive)."""
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    def measure(self) -> None:
        """Read the state, slip and contact forces at the end of the last step (see module)."""
        q = self._qpos.tolist()  # Python floats: cheaper to index than numpy scalars
        a = self._root_qadr
        w, qx, qy, qz = q[a + 3:a + 7]
        # the yaw of the root quaternion, unwrapped: the change from the last yaw wrapped
        # into [-pi, pi) (as envs.angles.wrap_angle, written out for speed)
        change = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)) - self._yaw
        yaw = self._yaw + (change - _TWO_PI * math.floor((change + math.pi) / _TWO_PI))
        self._yaw = yaw
        state = self.vehicle.read_state(q, q[a], q[a + 1], yaw)
        # Fresh list and array each tick (never mutated afterwards), so observations and
        # samples need no copies.
        self._state_list = state
        self._qpos_list = q  # fresh each tick: what the encoders of envs.sensing read
        self.state = np.array(state)
        # Velocity sensors and body poses are those of the end state: ``step`` ends with
        # mj_step1 (and ``place_state`` with mj_forward).
        self._g = self._sensordata.take(self._gather)

    @property
    def slip(self) -> np.ndarray:
        """(wheels, 2): velocity of each wheel's material point at its contact, along and
        across the wheel [m/s], at the end of the last control tick."""
        return (self._slip_matrix @ self._g).reshape(self._nw, 2)

    @property
    def contact_force(self) -> np.ndarray:
        """(wheels,): normal contact force of each wheel during the last physics step [N]."""
        return self._g[3 * self._nw:].copy()

    @property
    def reward(self) -> float:
        """Minus the distance of the measured state from the set point (the origin)."""
        return -math.hypot(*self._state_list)

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (k, 3) and wxyz quaternions (k, 4) of ``pose_bodies`` (after ``measure``)."""
        d = self._d
        return d.xpos[self._pose_ids], d.xquat[self._pose_ids]  # a gather is a copy

    # -- actuation ----------------------------------------------------------------------------
    def apply_action(self, action: Any) -> None:
        """Map the thesis input to the actuators for the next control tick (see module)."""
        if type(action) is np.ndarray and action.dtype == _FLOAT and action.ndim == 1:
            u = action.tolist()
        else:
            u = [float(a) for a in np.ravel(np.asarray(action, dtype=float))]
        if len(u) != self.m:
            raise ValueError(
                f"{self.system.name}: action must have {self.m} components "
                f"({', '.join(self.system.input_names)}), got {len(u)}")
        # a finite sum of finite components is the common case; only then is the full check
        # skipped (a sum can overflow, so a non-finite sum is checked component by component)
        if not math.isfinite(sum(u)) and not all(map(math.isfinite, u)):
            raise ValueError(f"{self.system.name}: action {u} has NaN or infinite components")
        self._actuate(u)
        self.action_applied = np.array(self._applied)

    def _actuate(self, u: list[float]) -> None:
        """:meth:`apply_action` for a list of ``m`` finite floats (checked by the caller);
        ``u`` is clipped in place and kept as ``_applied``."""
        clipped = False
        for i, lo, hi in self._bounds:
            if u[i] < lo:
                u[i] = lo
                clipped = True
            elif u[i] > hi:
                u[i] = hi
                clipped = True
        begin = self.steer_target
        dt = self.control_timestep
        if self._steer_pairs:
            lim = self._steering_limit
            end = []
            for k, i in self._steer_pairs:
                target = begin[k] + u[i] * dt
                if target > lim or target < -lim:
                    target = lim if target > 0 else -lim
                    u[i] = (target - begin[k]) / dt
                    clipped = True
                end.append(target)
        else:
            end = begin
        angles, steer_rates, drive_rates = self._joint_commands(
            self._state_list, begin, end, u, dt)
        act = self._act
        if self.steer_slew_rate is None:
            # ideal steering: each target starts the tick at the exact Ackermann angle
            for k, angle in zip(self._steer_act_list, angles):
                act[k] = angle
        else:
            # a servo: its target moves from where it is towards the Ackermann angle at the
            # end of the tick, no faster than the slew rate
            slew = self.steer_slew_rate
            for n, (k, angle) in enumerate(zip(self._steer_act_list, angles)):
                rate = (angle + steer_rates[n] * dt - act[k]) / dt
                steer_rates[n] = slew if rate > slew else -slew if rate < -slew else rate
        rates = steer_rates + drive_rates
        rates += rates  # servo rates, then the same as feedforward
        if self._ctrl_order is not None:
            self._ctrl[:] = self._ctrl_order(rates)
        else:
            self._ctrl[self._ctrl_perm] = rates
        if self._drive_pairs:
            qpos = self._qpos.tolist()
            targets = act.tolist()
            for qa, aa, limit in self._drive_pairs:
                lead = targets[aa] - qpos[qa]
                if lead > limit:
                    act[aa] = qpos[qa] + limit
                elif lead < -limit:
                    act[aa] = qpos[qa] - limit
        self.steer_target = end
        self._applied = u
        self.action_clipped = 1.0 if clipped else 0.0

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps that leave every position- and velocity-dependent quantity
        (body poses, velocity sensors) at the end state; ``PhysicsError`` names any MuJoCo
        warning they raised.

        This is dm_control's default stepping (``legacy_step=True``): ``mj_step1`` (kinematics,
        collisions, the velocity stage and their sensors) of the current state was done by the
        previous call, or by ``mj_forward`` in :meth:`place_state`, so ``mj_step2`` (actuation
        with the new controls, constraint forces, integration) finishes the first step,
        ``mj_step`` does the other ``nstep - 1`` and ``mj_step1`` brings the derived quantities
        to the end state. The physics is that of ``mj_step`` bit for bit (tested), and the
        measurement needs no recomputation of the kinematics. RK4 has no such split:
        ``mj_step`` then ``mj_step1``. The warning check is a comparison of the counters (cheaper
        than dm_control's ``check_invalid_state``).
        """
        m, d = self._m, self._d
        before = self._warnings.tolist()
        if self._split_step:
            mujoco.mj_step2(m, d)
            if nstep > 1:
                mujoco.mj_step(m, d, nstep - 1)
        else:
            mujoco.mj_step(m, d, nstep)
        mujoco.mj_step1(m, d)
        after = self._warnings.tolist()
        if after != before:
            names = [n for n, b, a in zip(mujoco.mjtWarning.__members__, before, after) if a > b]
            raise control.PhysicsError(
                f"Physics state is invalid. Warning(s) raised: {', '.join(names)}")


def _flag(value: float) -> np.ndarray:
    flag = np.array([value])
    flag.flags.writeable = False
    return flag


_CLIPPED, _NOT_CLIPPED = _flag(1.0), _flag(0.0)


class VehicleTask(control.Task):
    """The dm_control ``Task``: action = thesis input, observation = measured state and slip,
    reward = minus the distance of the state from the set point (the origin).

    Episodes (``envs.episodes``): the start is ``x0`` when set, else a draw from
    ``start_region`` with the task's generator ``random`` (a seed, 0 unless given, or a numpy
    ``Generator``): the same seed gives the same sequence of starts.
    With ``rules``, an episode ends (discount 0) when the vehicle is parked, leaves the domain
    or the state is not finite, and :class:`VehicleEnvironment` ends it on a simulator
    instability and truncates it at ``rules.time_limit``; ``status`` says why it ended
    (``running`` before). Without ``rules`` (the runner's closed loop, which checks these
    itself) an episode never ends on its own.
    """

    def __init__(self, x0: np.ndarray | None = None, rules: EpisodeRules | None = None,
                 start_region: StartRegion = StartRegion(),
                 random: int | np.random.Generator = 0) -> None:
        self.x0 = x0
        self.rules = rules
        self.start_region = start_region
        self.random = np.random.default_rng(random)
        self.status = RUNNING
        self._episode: Episode | None = None
        self._settling = False

    def initialize_episode(self, physics: VehiclePhysics) -> None:
        x0 = self.x0 if self.x0 is not None else self.start_region.sample(physics.system,
                                                                          self.random)
        physics.place_state(np.asarray(x0, dtype=float))
        self.begin_episode(physics)

    def begin_episode(self, physics: VehiclePhysics) -> None:
        """Start the episode's checks afresh (after placing, and again after settling)."""
        self.status = RUNNING
        if self.rules is not None:
            if self._episode is None or self._episode.system is not physics.system:
                self._episode = Episode(physics.system, self.rules)
            self._episode.reset()

    def before_step(self, action: Any, physics: VehiclePhysics) -> None:
        physics.apply_action(action)

    def after_step(self, physics: VehiclePhysics) -> None:
        physics.measure()
        if self._episode is not None and not self._settling:
            self.status = self._episode.check(physics.data.time, physics.state) or RUNNING

    def action_spec(self, physics: VehiclePhysics) -> specs.BoundedArray:
        return specs.BoundedArray(
            shape=(physics.m,), dtype=np.float64, minimum=physics.input_low,
            maximum=physics.input_high, name=",".join(physics.system.input_names))

    def get_observation(self, physics: VehiclePhysics) -> dict[str, np.ndarray]:
        # state, action_applied and the gathered sensor values behind slip and contact_force
        # are fresh arrays every tick (see VehiclePhysics); the action_clipped flag is one of
        # two shared read-only arrays. A plain dict keeps its insertion order.
        g = physics._g
        return {
            "state": physics.state,
            "slip": (physics._slip_matrix @ g).reshape(physics._nw, 2),
            "contact_force": g[physics._force_slice],
            "action_applied": physics.action_applied,
            "action_clipped": _CLIPPED if physics.action_clipped else _NOT_CLIPPED,
        }

    def get_reward(self, physics: VehiclePhysics) -> float:
        return physics.reward

    def get_termination(self, physics: VehiclePhysics) -> float | None:
        # a timeout is a truncation: the environment's step limit ends it with discount 1
        return 0.0 if self.status not in (RUNNING, TIMEOUT) else None

    def observation_spec(self, physics: VehiclePhysics) -> OrderedDict:
        obs = self.get_observation(physics)
        return OrderedDict((k, specs.Array(v.shape, v.dtype, name=k)) for k, v in obs.items())

    def after_episode(self, physics: VehiclePhysics) -> None:
        pass


class VehicleEnvironment(control.Environment):
    """The dm_control ``Environment`` of a vehicle: dm_control's, plus settling and the end of
    an episode on a simulator instability.

    ``reset()`` places the vehicle (the task's ``initialize_episode``) and, with
    ``settle_time > 0``, lets it :meth:`settle`. With the task's ``rules``, a MuJoCo warning
    during ``step`` ends the episode (status ``simulator_instability``, discount 0) instead of
    raising ``PhysicsError``.
    """

    def __init__(self, physics: VehiclePhysics, task: VehicleTask, settle_time: float = 0.0,
                 **kwargs: Any) -> None:
        super().__init__(physics, task, **kwargs)
        self.settle_time = float(settle_time)

    def settle(self, seconds: float) -> None:
        """``seconds`` at rest with zero input, wheels on the floor, then time restarts at 0
        (the settling of ``VehicleEnv.reset``)."""
        physics, task = self._physics, self._task
        zero = np.zeros(physics.m)
        task._settling = True
        try:
            # dm_control's step without its bookkeeping (a step limit shorter than the
            # settling must not end the episode before it starts)
            for _ in range(round(seconds / physics.control_timestep)):
                task.before_step(zero, physics)
                physics.step(self._n_sub_steps)
                task.after_step(physics)
        finally:
            task._settling = False
        physics.data.time = 0.0
        self._step_count = 0
        self._reset_next_step = False
        task.begin_episode(physics)

    def reset(self) -> dm_env.TimeStep:
        timestep = super().reset()
        if self.settle_time <= 0:
            return timestep
        self.settle(self.settle_time)
        return dm_env.restart(self._task.get_observation(self._physics))

    def step(self, action: Any) -> dm_env.TimeStep:
        task = self._task
        if task.rules is None or self._reset_next_step:
            return super().step(action)
        try:
            return super().step(action)
        except control.PhysicsError:
            task.status = SIMULATOR_INSTABILITY
            self._reset_next_step = True
            physics = self._physics
            return dm_env.termination(task.get_reward(physics), task.get_observation(physics))
