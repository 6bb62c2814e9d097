"""MuJoCo vehicles as dm_control environments driven by the thesis' kinematic inputs.

What every vehicle shares lives here; the geometry of each vehicle (how its kinematic state is
read from the simulation and how its inputs become wheel and steering commands) lives in
``envs/unicycle.py``, ``envs/fwd_car.py``, ``envs/trailer_robot.py`` and ``envs/fire_truck.py``.
The models are the MJCF files in ``assets/`` (see ``docs/vehicles.md``).

Use::

    from envs import physics
    env = physics.make("fwd_car", control_timestep=0.01, friction_scale=0.8)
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
import os
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")  # dm_control imports a GL backend; we render nothing

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.mujoco import wrapper as dm_wrapper  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_env import specs  # noqa: E402

from envs import systems  # noqa: E402
from envs.control import Command, Controller, ControllerFailure  # noqa: E402
from envs.trajectory import (  # noqa: E402
    CONTROLLER_FAILURE,
    CONVERGED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NAN,
    SIMULATOR_INSTABILITY,
    TIMEOUT,
    Trajectory,
)

__all__ = ["VEHICLES", "ASSETS", "Vehicle", "VehiclePhysics", "VehicleTask", "VehicleEnv",
           "make", "vehicle_class", "load_model"]

ASSETS = Path(__file__).resolve().parent.parent / "assets"
VEHICLES = ("unicycle", "fwd_car", "trailer_robot", "fire_truck")

_FLOAT = np.dtype(float)
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE,
}


_TWO_PI = 2.0 * math.pi


def wrap_angle(a: float) -> float:
    """``a`` mapped to ``(-pi, pi]``."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def yaw_of(w: float, x: float, y: float, z: float) -> float:
    """Yaw (rotation about the world z axis) of the unit quaternion ``(w, x, y, z)``."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion ``(w, x, y, z)`` of a pure rotation by ``yaw`` about z."""
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))


class Vehicle:
    """What one MuJoCo vehicle knows: its MJCF, how to read and place its kinematic state and
    how to turn the thesis model's inputs into joint rates and steering angles.

    Subclasses (one module per vehicle) set the class attributes and implement
    :meth:`read_state`, :meth:`place` and :meth:`joint_commands`.

    Attributes:
        system_name: the catalogue name of the kinematic model (``envs.systems``).
        scene: MJCF scene file in ``assets/``.
        root_body: the free body whose origin is the thesis reference point.
        pose_bodies: bodies whose poses are recorded (root first).
        wheels: wheel names; each has sensors ``<w>_contact_velocity`` (velocimeter at the
            contact, in the frame of the wheel's non-spinning parent), ``<w>_spin_rate`` and
            ``<w>_load`` (touch), and a collision geom ``<w>_collision``.
        steer_joints, drive_joints: actuated joints, each with actuators ``<joint>_servo``
            (intvelocity) and ``<joint>_rate`` (velocity).
        steer_states, steer_inputs: indices, in the state and in the input, of the virtual
            steering angles and of the rates that drive them (same order).
        input_low, input_high: physical bounds of the inputs (same units as the model).
        steering_limit: bound on every virtual steering angle [rad].
    """

    system_name: str = ""
    scene: str = ""
    root_body: str = ""
    pose_bodies: tuple[str, ...] = ()
    wheels: tuple[str, ...] = ()
    steer_joints: tuple[str, ...] = ()
    drive_joints: tuple[str, ...] = ()
    steer_states: tuple[int, ...] = ()
    steer_inputs: tuple[int, ...] = ()
    input_low: tuple[float, ...] = ()
    input_high: tuple[float, ...] = ()
    steering_limit: float = 1.0

    def __init__(self, model: mujoco.MjModel) -> None:
        self.radius = {
            w: float(model.geom_size[model.geom(f"{w}_collision").id, 0]) for w in self.wheels
        }
        self.qadr = {}
        for j in (*self.steer_joints, *self.drive_joints, *self._extra_joints()):
            self.qadr[j] = int(model.jnt_qposadr[model.joint(j).id])

    def _extra_joints(self) -> tuple[str, ...]:
        """Further joints whose ``qpos`` the vehicle reads (e.g. the trailer hitch)."""
        return ()

    # -- to implement per vehicle -----------------------------------------------------------
    def read_state(self, qpos: np.ndarray, x: float, y: float, yaw: float) -> list[float]:
        """The kinematic state from joint positions, the root's ``(x, y)`` and unwrapped yaw."""
        raise NotImplementedError

    def place(self, qpos: np.ndarray, state: np.ndarray) -> tuple[float, float, float]:
        """Write the joint angles of ``state`` into ``qpos``; return the root's (x, y, yaw)."""
        raise NotImplementedError

    def joint_commands(
        self, x: Sequence[float], steer_begin: Sequence[float], steer_end: Sequence[float],
        u: Sequence[float], dt: float,
    ) -> tuple[list[float], list[float], list[float]]:
        """Joint commands over one control tick of length ``dt``.

        ``x`` is the measured state, ``steer_begin``/``steer_end`` the virtual steering targets
        at the start and end of the tick, ``u`` the applied input. Returns the steering joints'
        target angles at the start of the tick, their rates over the tick and the drive joints'
        rates [rad/s] (in the order of ``steer_joints`` and ``drive_joints``).
        """
        raise NotImplementedError


def ackermann_angle(tan_phi: float, lateral: float, wheelbase: float) -> float:
    """Steering angle of a wheel at lateral offset ``lateral`` (+ left) on an axle
    ``wheelbase`` ahead of the rear axle when the virtual middle wheel steers by
    ``atan(tan_phi)``: the wheel's normal passes through the instantaneous centre on the rear
    axle line (kinematic car, thesis eq. (1.2)-(1.12))."""
    return math.atan2(tan_phi, 1.0 - lateral * tan_phi / wheelbase)


def ackermann_virtual(delta: float, lateral: float, wheelbase: float) -> float:
    """Inverse of :func:`ackermann_angle`: the virtual steering angle of a wheel angle."""
    t = math.tan(delta)
    return math.atan2(t, 1.0 + lateral * t / wheelbase)


def ackermann_speed(tan_phi: float, lateral: float, wheelbase: float) -> float:
    """Speed of a steered wheel at ``lateral`` per unit rear-axle-midpoint speed."""
    a = 1.0 - lateral * tan_phi / wheelbase
    return math.sqrt(a * a + tan_phi * tan_phi)


class VehiclePhysics(dm_mujoco.Physics):
    """dm_control ``Physics`` of one vehicle: binds the vehicle's names to MuJoCo indices and
    does the per-tick work (action mapping and measurement) with preallocated buffers."""

    def bind_vehicle(self, vehicle: Vehicle, control_timestep: float) -> None:
        m = self.model.ptr
        self.vehicle = vehicle
        self.control_dt = control_timestep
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
        qpos[a:a + 3] = (px, py, m.body_pos[m.body(v.root_body).id][2])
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
        # yaw_of the root quaternion, unwrapped by wrap_angle of the change (written out)
        change = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)) - self._yaw
        yaw = self._yaw + (change - _TWO_PI * math.floor((change + math.pi) / _TWO_PI))
        self._yaw = yaw
        state = self.vehicle.read_state(q, q[a], q[a + 1], yaw)
        # Fresh list and array each tick (never mutated afterwards), so observations and
        # samples need no copies.
        self._state_list = state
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
        dt = self.control_dt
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
        rates = steer_rates + drive_rates
        self._ctrl[self._ctrl_perm] = rates + rates  # servo rates, then the same as feedforward
        act = self._act
        for k, angle in zip(self._steer_act_list, angles):
            act[k] = angle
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
    reward = minus the distance of the state from the set point (the origin)."""

    def __init__(self, x0: np.ndarray | None = None) -> None:
        self.x0 = x0

    def initialize_episode(self, physics: VehiclePhysics) -> None:
        x0 = self.x0 if self.x0 is not None else physics.system.set_point
        physics.place_state(np.asarray(x0, dtype=float))

    def before_step(self, action: Any, physics: VehiclePhysics) -> None:
        physics.apply_action(action)

    def after_step(self, physics: VehiclePhysics) -> None:
        physics.measure()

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
        return None

    def observation_spec(self, physics: VehiclePhysics) -> OrderedDict:
        obs = self.get_observation(physics)
        return OrderedDict((k, specs.Array(v.shape, v.dtype, name=k)) for k, v in obs.items())

    def after_episode(self, physics: VehiclePhysics) -> None:
        pass


# ----------------------------------------------------------------------------------------
# Model loading with option changes
# ----------------------------------------------------------------------------------------

_MODEL_OPTIONS = ("timestep", "integrator", "friction_scale", "wheel_friction", "mass_scale",
                  "body_mass_scale", "drive_gain_scale", "steer_gain_scale")
_ENV_OPTIONS = ("control_timestep", "convergence_hold", "settle_time")
OPTIONS = _MODEL_OPTIONS + _ENV_OPTIONS


def vehicle_class(name: str) -> type[Vehicle]:
    """The :class:`Vehicle` subclass of ``name``; ``ValueError`` names the four vehicles."""
    if name == "unicycle":
        from envs.unicycle import Unicycle
        return Unicycle
    if name == "fwd_car":
        from envs.fwd_car import FwdCar
        return FwdCar
    if name == "trailer_robot":
        from envs.trailer_robot import TrailerRobot
        return TrailerRobot
    if name == "fire_truck":
        from envs.fire_truck import FireTruck
        return FireTruck
    raise ValueError(
        f"no MuJoCo vehicle for system {name!r}; the mujoco backend has: {', '.join(VEHICLES)}")


def load_model(
    name: str,
    timestep: float = 0.002,
    integrator: str = "discrete",
    friction_scale: float = 1.0,
    wheel_friction: Mapping[str, float] | None = None,
    mass_scale: float = 1.0,
    body_mass_scale: Mapping[str, float] | None = None,
    drive_gain_scale: float = 1.0,
    steer_gain_scale: float = 1.0,
) -> mujoco.MjModel:
    """Compile the scene of vehicle ``name`` and apply model changes through ``MjModel`` fields
    (the MJCF files are never edited).

    Args:
        timestep: physics step [s].
        integrator: one of ``euler, rk4, implicit, implicitfast, discrete``.
        friction_scale: factor on the sliding friction of every wheel and caster.
        wheel_friction: absolute sliding friction per wheel name (after ``friction_scale``).
        mass_scale: factor on every body's mass and inertia.
        body_mass_scale: factor per body name (mass and inertia), after ``mass_scale``.
        drive_gain_scale, steer_gain_scale: factors on the stiffness and the rate gain of the
            drive and steering servos.
    """
    cls = vehicle_class(name)
    model = mujoco.MjModel.from_xml_path(str(ASSETS / cls.scene))
    if not (timestep > 0 and math.isfinite(timestep)):
        raise ValueError(f"timestep must be a positive number of seconds, got {timestep!r}")
    model.opt.timestep = timestep
    if integrator not in _INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; valid: {', '.join(_INTEGRATORS)}")
    model.opt.integrator = _INTEGRATORS[integrator]
    contact_geoms = [g for g in range(model.ngeom) if model.geom_conaffinity[g] and
                     model.geom_bodyid[g] != 0]
    model.geom_friction[contact_geoms, 0] *= float(friction_scale)
    if wheel_friction:
        for wheel, mu in wheel_friction.items():
            if wheel not in cls.wheels:
                raise ValueError(f"{name}: unknown wheel {wheel!r}; wheels: {', '.join(cls.wheels)}")
            model.geom_friction[model.geom(f"{wheel}_collision").id, 0] = float(mu)
    scale = np.full(model.nbody, float(mass_scale))
    if body_mass_scale:
        for body, s in body_mass_scale.items():
            try:
                bid = model.body(body).id
            except KeyError:
                valid = [model.body(i).name for i in range(1, model.nbody)]
                raise ValueError(f"{name}: unknown body {body!r}; bodies: {', '.join(valid)}") from None
            scale[bid] *= float(s)
    if np.any(scale <= 0):
        raise ValueError("mass scales must be positive")
    model.body_mass[:] *= scale
    model.body_inertia[:] *= scale[:, None]
    for a in range(model.nu):
        aname = model.actuator(a).name
        joint = model.joint(model.actuator_trnid[a, 0]).name
        factor = steer_gain_scale if joint.endswith("_steer") else drive_gain_scale
        if aname.endswith("_servo"):  # intvelocity: gain kp, bias (0, -kp, -kv)
            model.actuator_gainprm[a, 0] *= factor
            model.actuator_biasprm[a, 1:3] *= factor
        elif aname.endswith("_rate"):  # velocity: gain kv, bias (0, 0, -kv)
            model.actuator_gainprm[a, 0] *= factor
            model.actuator_biasprm[a, 2] *= factor
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # derived quantities of the changed masses
    return model


# ----------------------------------------------------------------------------------------
# The environment object the runner drives
# ----------------------------------------------------------------------------------------


@dataclass
class _OpenLoop:
    """A controller that plays ``inputs(t)`` (used by :meth:`VehicleEnv.drive`)."""

    inputs: Callable[[float], Sequence[float]]

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        pass

    def __call__(self, t: float, x: np.ndarray) -> Command:
        return Command(u=np.asarray(self.inputs(t), dtype=float), phase="open_loop")


class _Samples:
    """The samples of a physics rollout, one per control tick.

    Each tick keeps references to what ``measure`` and ``_actuate`` made fresh for it (the
    state and input lists, the gathered sensor values) and copies of the body poses, as one
    tuple (a single append, so an interrupt never leaves a partial sample); slip and contact
    forces are computed from the stacked sensor values in :meth:`trajectory`, with the same
    arithmetic (a matrix-vector product per sample) as ``VehiclePhysics.slip``. The result is
    the :class:`~envs.trajectory.Trajectory` that ``TrajectoryBuilder`` would build from the
    same samples.
    """

    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def add(self, t: float, phys: VehiclePhysics, u: list[float], phase: str,
            diag: dict) -> None:
        # Whole xpos/xquat copies: a plain copy of a dozen rows is cheaper than a gather of
        # the pose bodies; the pose bodies are picked once, in ``trajectory``.
        d = phys._d
        self.rows.append((t, phys._state_list, u, phase, diag, phys._g, d.xpos.copy(),
                          d.xquat.copy(), phys.action_clipped))

    def trajectory(self, system: systems.DriftFreeSystem, backend: str, phys: VehiclePhysics,
                   status: str, reason: str, n_commands: int, meta: dict) -> Trajectory:
        N, nw, nbody = len(self.rows), phys._nw, phys._m.nbody
        t, x, u, phase, diag, sensors, pos, quat, clipped = (
            list(c) for c in zip(*self.rows)) if N else ([] for _ in range(9))
        g = np.array(sensors, dtype=float).reshape(N, 4 * nw)
        slip = np.matmul(phys._slip_matrix, g[:, :, None])[..., 0].reshape(N, nw, 2)
        keys: list[str] = []
        for d in diag:
            for key in d:
                if key not in keys:
                    keys.append(key)
        diagnostics = {key: np.array([float(d.get(key, math.nan)) for d in diag])
                       for key in keys}
        channels = {
            "slip": slip,
            "contact_force": g[:, 3 * nw:].copy(),
            "body_pos": np.array(pos, dtype=float).reshape(N, nbody, 3)[:, phys._pose_ids],
            "body_quat": np.array(quat, dtype=float).reshape(N, nbody, 4)[:, phys._pose_ids],
            "action_clipped": np.array(clipped, dtype=float),
        }
        return Trajectory(
            system=system.name, backend=backend, t=np.array(t, dtype=float),
            x=np.array(x, dtype=float).reshape(N, system.n),
            u=np.array(u, dtype=float).reshape(N, system.m),
            phase=phase, diagnostics=diagnostics, channels=channels,
            status=status, reason=reason, n_commands=n_commands, switch_times=[], meta=meta)


class VehicleEnv:
    """A MuJoCo vehicle behind the shared closed-loop API (``system``, ``backend``,
    ``rollout``), with the dm_control environment in ``environment``.

    Args:
        name: one of :data:`VEHICLES`.
        control_timestep: time between controller calls [s] (a multiple of the timestep).
        convergence_hold: a rollout converges when ``||x|| <= tol`` has held this long [s].
        settle_time: time at rest, wheels on the floor, after placing at ``x0`` [s].
        **model_options: see :func:`load_model`.
    """

    backend = "mujoco"

    def __init__(self, name: str, control_timestep: float = 0.01, convergence_hold: float = 0.2,
                 settle_time: float = 0.1, **model_options: Any) -> None:
        unknown = set(model_options) - set(_MODEL_OPTIONS)
        if unknown:
            raise TypeError(f"unknown option(s) {', '.join(sorted(unknown))} for the mujoco "
                            f"backend; valid options: {', '.join(OPTIONS)}")
        self.name = name
        model = load_model(name, **model_options)
        h = model.opt.timestep
        n_sub = round(control_timestep / h)
        if n_sub < 1 or abs(n_sub * h - control_timestep) > 1e-9 * max(1.0, control_timestep):
            raise ValueError(f"control_timestep {control_timestep} must be a positive multiple "
                             f"of the physics timestep {h}")
        self.physics = VehiclePhysics.from_model(dm_wrapper.MjModel(model))
        self.vehicle = vehicle_class(name)(self.physics.model.ptr)
        self.physics.bind_vehicle(self.vehicle, n_sub * h)
        self.system = self.physics.system
        self.task = VehicleTask()
        self.environment = control.Environment(
            self.physics, self.task, n_sub_steps=n_sub, legacy_step=True)
        self.control_timestep = n_sub * h
        self.n_sub_steps = n_sub
        self.convergence_hold = float(convergence_hold)
        self.settle_time = float(settle_time)

    def __repr__(self) -> str:
        return (f"VehicleEnv({self.name!r}, timestep={self.physics.model.opt.timestep}, "
                f"control_timestep={self.control_timestep})")

    # -- episode control ----------------------------------------------------------------------
    def reset(self, x0: Sequence[float]) -> np.ndarray:
        """Place the vehicle at ``x0``, let it settle on its wheels with zero input, return the
        measured state (time restarts at 0 after settling)."""
        self.task.x0 = np.asarray(x0, dtype=float)
        self.environment.reset()
        zero = np.zeros(self.system.m)
        for _ in range(round(self.settle_time / self.control_timestep)):
            self.environment.step(zero)
        self.physics.data.time = 0.0
        return self.physics.state.copy()

    def step(self, u: Sequence[float]) -> None:
        """One control tick with input ``u`` (raises ``ValueError`` on NaN, PhysicsError on a
        MuJoCo warning)."""
        self.environment.step(u)

    # -- closed loop ---------------------------------------------------------------------------
    def rollout(self, controller: Controller, x0: Sequence[float], t_final: float,
                tol: float = 0.02, t0: float = 0.0) -> Trajectory:
        """Run ``controller`` on the vehicle from ``x0`` until convergence or ``t_final``.

        The controller is called every control tick with the measured state; its command's
        ``input(t, x)`` (at the tick's time and measured state) is applied for the tick
        (guards and ``until`` are ignored, see ``envs.control``). Stops with ``converged`` once ``||x|| <= tol`` has held for
        ``convergence_hold`` seconds, ``timeout`` at ``t_final``, ``left_domain`` when the state
        leaves the model's domain, ``nan``, ``simulator_instability`` (a MuJoCo warning, named),
        ``controller_failure`` or ``interrupted``. Samples are one per control tick.

        The loop does what ``environment.step`` does (``apply_action``, ``n_sub_steps`` physics
        steps, ``measure``) without dm_control's bookkeeping and observation dictionary, and
        keeps each sample as the lists and arrays that ``measure`` made fresh for it; the
        channels are stacked once at the end (``docs/benchmarks.md``: this is what made the
        closed loop cheap next to ``mj_step``).
        """
        sys = self.system
        x = self.reset(x0)
        controller.reset(x.copy(), t0)
        phys = self.physics
        meta = dict(timestep=phys.model.opt.timestep, control_timestep=self.control_timestep,
                    wheels=list(self.vehicle.wheels), bodies=list(self.vehicle.pose_bodies),
                    tol=tol, convergence_hold=self.convergence_hold)
        samples = _Samples()
        dt = self.control_timestep
        m = sys.m
        n_sub = self.n_sub_steps
        hold = self.convergence_hold - 1e-12
        set_point = sys.set_point if np.any(sys.set_point) else None  # x - 0 is x, bit for bit
        in_domain = sys.in_domain
        isfinite = math.isfinite
        k = 0
        n_commands = 0
        inside_since: float | None = None
        phase, diag = "", {}
        last_t = -math.inf
        status, reason = TIMEOUT, f"t_final = {t_final} s reached"
        try:
            while True:
                t = t0 + k * dt
                xs = phys._state_list
                x = phys.state
                if not all(map(isfinite, xs)):
                    status, reason = NAN, f"measured state {x.tolist()} is not finite at t = {t:.3f}"
                    break
                if not in_domain(xs):
                    status, reason = LEFT_DOMAIN, (f"state {np.round(x, 4).tolist()} left the "
                                                   f"domain of {sys.name} at t = {t:.3f}")
                    break
                e = x if set_point is None else x - set_point
                if math.sqrt(e.dot(e)) <= tol:  # = np.linalg.norm(e), without its overhead
                    inside_since = t if inside_since is None else inside_since
                    if t - inside_since >= hold:
                        status, reason = CONVERGED, (f"||x|| <= {tol} held for "
                                                     f"{self.convergence_hold} s at t = {t:.3f}")
                        break
                else:
                    inside_since = None
                if t >= t_final - 1e-9:
                    break
                try:
                    cmd = controller(t, x.copy())
                except ControllerFailure as exc:
                    status, reason = CONTROLLER_FAILURE, str(exc)
                    break
                n_commands += 1
                phase, diag = cmd.phase, dict(cmd.diagnostics)
                u = cmd.input(t, x)
                ul = u.tolist() if u.shape == (m,) else None
                if ul is None or not all(map(isfinite, ul)):
                    status, reason = NAN, (f"controller input {np.ravel(u).tolist()} at t = {t:.3f} "
                                           f"is not a finite vector of length {m}")
                    break
                try:
                    phys._actuate(ul)
                    samples.add(t, phys, phys._applied, phase, diag)
                    last_t = t
                    phys.step(n_sub)
                except control.PhysicsError as exc:
                    status, reason = SIMULATOR_INSTABILITY, f"at t = {t:.3f}: {exc}"
                    break
                phys.measure()
                k += 1
        except KeyboardInterrupt:
            status, reason = INTERRUPTED, "interrupted by the user (KeyboardInterrupt)"
        phys.action_applied = np.array(phys._applied)
        t_end = t0 + k * dt
        if last_t < t_end - 1e-12:  # the state reached at t_end (not after a failed step)
            samples.add(t_end, phys, [0.0] * m, phase, diag)
        return samples.trajectory(sys, self.backend, phys, status, reason, n_commands, meta)

    def drive(self, inputs: Callable[[float], Sequence[float]], x0: Sequence[float],
              duration: float) -> Trajectory:
        """Open-loop driving: apply ``inputs(t)`` (held over each control tick) for ``duration``
        seconds from ``x0``; never stops for convergence."""
        return self.rollout(_OpenLoop(inputs), x0, duration, tol=-1.0)


def make(system_name: str, **options: Any) -> VehicleEnv:
    """The MuJoCo environment of ``system_name`` (one of :data:`VEHICLES`); ``options`` are
    those of :class:`VehicleEnv` and :func:`load_model`. ``ValueError`` for other systems."""
    if system_name not in VEHICLES:
        raise ValueError(f"no MuJoCo vehicle for system {system_name!r}; the mujoco backend "
                         f"has: {', '.join(VEHICLES)}")
    return VehicleEnv(system_name, **options)
