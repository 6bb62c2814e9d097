"""The closed loop on a MuJoCo vehicle: :class:`VehicleEnv`, the physics backend of ``envs.make``.

A :class:`VehicleEnv` wraps the dm_control environment of one vehicle (``envs.physics``) behind
the shared closed-loop API (``system``, ``backend``, ``rollout``), calls the controller every
control tick with the measured state and returns the same
:class:`~envs.trajectory.Trajectory` as the ideal model, with the physics channels (slip,
contact forces, body poses, clipped actions).
"""

from __future__ import annotations

import bisect
import math
import struct
from itertools import chain
from operator import itemgetter, mul, sub
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from dm_control.mujoco import wrapper as dm_wrapper
from dm_control.rl import control

from envs import knobs
from envs.control import CONTROL_TIMESTEP, Command, Controller, ControllerFailure
from envs.drift_free import DriftFreeSystem
from envs.model import MODEL_OPTIONS, load_model
from envs.physics import RUNNING, VehicleEnvironment, VehiclePhysics, VehicleTask
from envs.scenes import Obstacles, Scene
from envs.sensing import SENSING, Estimator, SensorModel, make_estimator, pose_covariances
from envs.terrain import PUSH_OPTIONS, Push, Terrain
from envs.trajectory import (
    COLLISION,
    CONTROLLER_FAILURE,
    CONVERGED,
    DEFAULT_TOL,
    INTERRUPTED,
    LEFT_DOMAIN,
    NAN,
    SIMULATOR_INSTABILITY,
    SAMPLE_BUDGET,
    TIMEOUT,
    StopRun,
    Trajectory,
    attach_source,
    thinned,
)
from envs.vehicles import VEHICLES, vehicle_class

GROUND_MARGIN = 2.0
"""Distance [m] from the end of the ground at which a run ends with ``left_domain``: more
than any vehicle's reach from its reference point, so no wheel has left the ground."""

__all__ = ["OPTIONS", "VehicleEnv", "make"]

ENV_OPTIONS = ("control_timestep", "convergence_hold", "settle_time", "steer_slew_rate",
               "sensing", "sensing_seed", "sensors", *PUSH_OPTIONS)
OPTIONS = MODEL_OPTIONS + ENV_OPTIONS
"""Every keyword option of :func:`make`: the model's (``envs.model.load_model``) and the
environment's."""


@dataclass
class _OpenLoop:
    """A controller that plays ``inputs(t)`` (used by :meth:`VehicleEnv.drive`)."""

    inputs: Callable[[float], Sequence[float]]

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        pass

    def __call__(self, t: float, x: np.ndarray) -> Command:
        return Command(u=np.asarray(self.inputs(t), dtype=float), phase="open_loop")


EXTRA_CHANNELS = (("estimate", (-1,)), ("estimate_covariance", (3, 3)), ("push_force", (2,)))
"""The optional per-tick channels of a physics rollout, in the order of a sample's ``extra``:
what the controller saw (``sensing`` other than ideal), the covariance of its pose (a sample
keeps the estimate's whole covariance, ``Estimator.covariance``, whose pose block is taken
when the samples are stacked), the push on the root body (``envs.terrain.Push``)."""


class _Samples:
    """The samples of a physics rollout, one per control tick.

    Each tick keeps references to what ``measure`` and ``_actuate`` made fresh for it (the
    state and input lists, the gathered sensor values) as one tuple (a single append, so an
    interrupt never leaves a partial sample), and writes the body poses into row ``k`` of
    two preallocated arrays (grown by doubling up to the budget), where ``k`` is the
    sample's index among those kept: a copy into place, with nothing to stack at the end.
    A sample held back by the stride (past the budget) has its poses in the row after the
    kept ones until it is kept or replaced. Slip and contact forces are computed from the
    stacked sensor values in :meth:`trajectory`, with the same arithmetic (a matrix-vector
    product per sample) as ``VehiclePhysics.slip``. The result is the
    :class:`~envs.trajectory.Trajectory` that ``TrajectoryBuilder`` would build from the
    same samples.
    """

    def __init__(self, max_samples: int = SAMPLE_BUDGET) -> None:
        self.rows: list[tuple] = []
        self.max_samples = max(int(max_samples), 4)
        self.stride = 1
        self._offered = 0
        self._pending: tuple | None = None
        # rows of xpos / xquat per sample (all bodies: a plain copy of a dozen rows is
        # cheaper than a gather of the pose bodies, which are picked once, in ``trajectory``)
        self.pos = np.empty((0, 0, 3))
        self.quat = np.empty((0, 0, 4))

    def _put_poses(self, k: int, d: Any) -> None:
        """The body poses of ``d`` into row ``k`` of the pose arrays (grown if full)."""
        if k >= len(self.pos):
            cap = max(64, min(2 * len(self.pos), self.max_samples + 2), k + 1)
            pos, quat = np.empty((cap, *d.xpos.shape)), np.empty((cap, *d.xquat.shape))
            if k:
                pos[:k], quat[:k] = self.pos[:k], self.quat[:k]
            self.pos, self.quat = pos, quat
        self.pos[k] = d.xpos
        self.quat[k] = d.xquat

    def add(self, t: float, phys: VehiclePhysics, u: list[float], phase: str,
            diag: dict, extra: tuple | None = None) -> None:
        """One tick's sample; ``extra`` holds the tick's values of the optional channels
        (:data:`EXTRA_CHANNELS`: the estimate, its pose covariance, the push), kept or
        thinned with the sample."""
        row = (t, phys._state_list, u, phase, diag, phys._g, phys.action_clipped, extra)
        rows = self.rows
        if self.stride > 1:  # past the budget (envs.trajectory.SAMPLE_BUDGET): thinned
            self._offered += 1
            changed = phase != rows[-1][3]
            if not changed and self._offered % self.stride:
                self._pending = row
                self._put_poses(len(rows), phys._d)
                return
            if changed and self._pending is not None:
                rows.append(self._pending)  # its poses are in that row already
            self._pending = None
        k, d = len(rows), phys._d
        if k >= len(self.pos):
            self._put_poses(k, d)
        else:
            self.pos[k] = d.xpos
            self.quat[k] = d.xquat
        rows.append(row)
        if len(rows) > self.max_samples:
            keep = thinned([r[3] for r in rows], len(rows))
            if len(keep) > 3 * len(rows) // 4:
                keep = [i for i in range(len(rows)) if i % 2 == 0 or i == len(rows) - 1]
            self.rows = [rows[i] for i in keep]
            n = len(keep)
            self.pos[:n], self.quat[:n] = self.pos[keep], self.quat[keep]
            self.stride *= 2
            self._offered = 0

    def flush(self) -> None:
        """Keep the sample held back by the stride (the last one offered)."""
        if self._pending is not None:
            self.rows.append(self._pending)  # its poses are in that row already
            self._pending = None

    def trajectory(self, system: DriftFreeSystem, backend: str, phys: VehiclePhysics,
                   status: str, reason: str, n_commands: int, meta: dict) -> Trajectory:
        self.flush()
        if self.stride > 1:
            meta = {**meta, "sample_stride": self.stride}
        n = len(self.rows)
        return _stacked(self.rows, self.pos[:n], self.quat[:n], system, backend, phys, status,
                        reason, n_commands, meta)

    def source(self, system: DriftFreeSystem, backend: str, phys: VehiclePhysics,
               meta: dict) -> Callable[[float], tuple[int, Trajectory]]:
        """The rollout's ``samples_after(t)`` (``envs.trajectory.SampleSource``): the samples
        kept so far with a time after ``t``, stacked as :meth:`trajectory` stacks them."""

        def samples_after(t: float) -> tuple[int, Trajectory]:
            rows = self.rows
            lo, n = bisect.bisect_right(rows, t, key=_row_time), len(rows)
            return lo, _stacked(rows[lo:], self.pos[lo:n], self.quat[lo:n], system, backend,
                                phys, RUNNING, "the run goes on", 0, meta)
        return samples_after


def _row_time(row: tuple) -> float:
    return row[0]


def _floats(rows: list, width: int) -> np.ndarray:
    """(len(rows), width) floats of equal-length rows of numbers (what ``np.array`` of the
    rows gives, without building an array per row)."""
    return np.fromiter(chain.from_iterable(rows), float, len(rows) * width).reshape(
        len(rows), width)


def _diagnostic_columns(diag: list) -> dict[str, np.ndarray]:
    """The diagnostics of the samples as one column per name (first-seen order), NaN where a
    sample lacks the name: ``float`` of each value, as a table when every sample has every
    name (the common case), else name by name."""
    keys = list(dict.fromkeys(chain.from_iterable(diag)))
    if not keys:
        return {}
    try:
        values = itemgetter(*keys)
        if len(keys) == 1:
            table = np.fromiter(map(values, diag), float, len(diag)).reshape(len(diag), 1)
        else:
            table = _floats(list(map(values, diag)), len(keys))
    except (KeyError, ValueError, TypeError):  # a name missing at some samples
        return {key: np.array([float(d.get(key, math.nan)) for d in diag]) for key in keys}
    columns = np.ascontiguousarray(table.T)
    return {key: columns[j] for j, key in enumerate(keys)}


def _float_rows(rows: list[Sequence[float]]) -> np.ndarray:
    """(N, k) float64 array of N rows of k Python floats, packed in one call: ``np.array``
    of a list of sequences finds their shape and converts them element by element, several
    times slower for the short rows of a channel. Rows that are float64 arrays are stacked."""
    if type(rows[0]) is np.ndarray:  # arrays (the estimate's covariance): stacked as they are
        return np.stack(rows)
    n, k = len(rows), len(rows[0])
    out = np.empty((n, k))
    struct.pack_into(f"{n * k}d", out, 0, *chain.from_iterable(rows))
    return out


def _stacked(rows: list[tuple], pos: np.ndarray, quat: np.ndarray, system: DriftFreeSystem,
             backend: str, phys: VehiclePhysics, status: str, reason: str, n_commands: int,
             meta: dict) -> Trajectory:
    """The :class:`~envs.trajectory.Trajectory` of the sample rows of :class:`_Samples` and
    their body poses (``pos``, ``quat``: one row of every body's per sample)."""
    N, nw = len(rows), phys._nw
    t, x, u, phase, diag, sensors, clipped, extra = (
        list(c) for c in zip(*rows)) if N else ([] for _ in range(8))
    if N:
        g = np.concatenate(sensors).reshape(N, 4 * nw)
    else:
        g, nbody = np.zeros((0, 4 * nw)), phys._m.nbody
        pos, quat = np.zeros((0, nbody, 3)), np.zeros((0, nbody, 4))
    slip = np.matmul(phys._slip_matrix, g[:, :, None])[..., 0].reshape(N, nw, 2)
    channels = {
        "slip": slip,
        "contact_force": g[:, 3 * nw:].copy(),
        "body_pos": pos[:, phys._pose_ids],
        "body_quat": quat[:, phys._pose_ids],
        "action_clipped": np.array(clipped, dtype=float),
    }
    if N and extra[0] is not None:
        for k, (name, shape) in enumerate(EXTRA_CHANNELS):
            if extra[0][k] is not None:
                values = _float_rows([e[k] for e in extra])
                channels[name] = (pose_covariances(values) if name == "estimate_covariance"
                                  else values.reshape(N, *shape))
    return Trajectory(
        system=system.name, backend=backend, t=np.array(t, dtype=float),
        x=_floats(x, system.n), u=_floats(u, system.m),
        phase=phase, diagnostics=_diagnostic_columns(diag), channels=channels,
        status=status, reason=reason, n_commands=n_commands, switch_times=[], meta=meta)


class VehicleEnv:
    """A MuJoCo vehicle behind the shared closed-loop API (``system``, ``backend``,
    ``rollout``), with the dm_control environment in ``environment``.

    Args:
        name: one of :data:`VEHICLES`.
        control_timestep: time between controller calls [s] (a multiple of the timestep).
        convergence_hold: a rollout converges when ``||x|| <= tol`` has held this long [s].
        settle_time: time at rest, wheels on the floor, after placing at ``x0`` [s].
        steer_slew_rate: the fastest a steering servo's target turns [rad/s] (``None``: ideal
            steering, the target set to the commanded Ackermann angle at every tick).
        sensing: what the controller sees (``envs.sensing``): ``ideal`` (the true state),
            ``odometry`` or ``fused`` (estimates). Convergence is always judged on the truth.
        sensing_seed: seed of the sensors' noise.
        sensors: :class:`~envs.sensing.SensorModel` fields to override, by name.
        push_force, push_direction, push_time, push_duration: a push on the root body
            (``envs.terrain.Push``).
        **model_options: see :func:`load_model` (the terrain among them).
    """

    backend = "mujoco"

    def __init__(self, name: str, control_timestep: float = CONTROL_TIMESTEP,
                 convergence_hold: float = 0.2,
                 settle_time: float = 0.1, steer_slew_rate: float | None = None,
                 sensing: str = "ideal", sensing_seed: int = 0,
                 sensors: SensorModel | dict | None = None, **model_options: Any) -> None:
        self.push = Push.of({k: model_options.pop(k) for k in PUSH_OPTIONS
                             if k in model_options})
        unknown = set(model_options) - set(MODEL_OPTIONS)
        if unknown:
            raise TypeError(f"unknown option(s) {', '.join(sorted(unknown))} for the mujoco "
                            f"backend; valid options: {', '.join(OPTIONS)}")
        self.name = name
        knobs.number("control_timestep", control_timestep, knobs.Range(lo=0.0, hi=1.0,
                                                                       lo_open=True))
        knobs.number("convergence_hold", convergence_hold, knobs.Range(lo=0.0, hi=60.0))
        knobs.number("settle_time", settle_time, knobs.Range(lo=0.0, hi=60.0))
        model = load_model(name, **model_options)
        h = model.opt.timestep
        n_sub = round(control_timestep / h)
        if n_sub < 1 or abs(n_sub * h - control_timestep) > 1e-9 * max(1.0, control_timestep):
            raise ValueError(f"control_timestep {control_timestep} must be a positive multiple "
                             f"of the physics timestep {h}")
        self.physics = VehiclePhysics.from_model(dm_wrapper.MjModel(model))
        self.vehicle = vehicle_class(name)(self.physics.model.ptr)
        self.physics.bind_vehicle(self.vehicle, n_sub * h)
        self.physics.terrain = Terrain.of(model_options)
        self.scene = Scene.of(model_options)
        self.obstacles = Obstacles(self.physics.model.ptr) if self.scene.has_obstacles else None
        if steer_slew_rate is not None and not (math.isfinite(steer_slew_rate)
                                                and steer_slew_rate > 0):
            raise ValueError(f"steer_slew_rate must be a positive rate [rad/s], got "
                             f"{steer_slew_rate!r}")
        self.physics.steer_slew_rate = None if steer_slew_rate is None else float(steer_slew_rate)
        self.system = self.physics.system
        self.task = VehicleTask()
        # The environment places on reset and this class settles (``reset``), so that a plain
        # ``environment.reset()`` leaves the vehicle where it was placed.
        self.environment = VehicleEnvironment(
            self.physics, self.task, n_sub_steps=n_sub, legacy_step=True)
        self.control_timestep = n_sub * h
        self.n_sub_steps = n_sub
        self.convergence_hold = float(convergence_hold)
        self.settle_time = float(settle_time)
        if sensing not in SENSING:
            raise ValueError(f"unknown sensing {sensing!r}; valid: {', '.join(SENSING)}")
        self.sensing = sensing
        self.estimator: Estimator | None = make_estimator(
            sensing, self.vehicle, self.physics.model.ptr, self.control_timestep, sensors,
            sensing_seed)

    def __repr__(self) -> str:
        return (f"VehicleEnv({self.name!r}, timestep={self.physics.model.opt.timestep}, "
                f"control_timestep={self.control_timestep})")

    # -- episode control ----------------------------------------------------------------------
    def reset(self, x0: Sequence[float]) -> np.ndarray:
        """Place the vehicle at ``x0``, let it settle on its wheels with zero input, return the
        measured state (time restarts at 0 after settling)."""
        self.task.x0 = np.asarray(x0, dtype=float)
        self.environment.reset()
        self.environment.settle(self.settle_time)
        return self.physics.state.copy()

    def step(self, u: Sequence[float]) -> None:
        """One control tick with input ``u`` (raises ``ValueError`` on NaN, PhysicsError on a
        MuJoCo warning)."""
        self.environment.step(u)

    # -- closed loop ---------------------------------------------------------------------------
    def rollout(self, controller: Controller, x0: Sequence[float], t_final: float,
                tol: float = DEFAULT_TOL["mujoco"], t0: float = 0.0,
                monitor: Callable[[float, np.ndarray, np.ndarray, str], None] | None = None
                ) -> Trajectory:
        """Run ``controller`` on the vehicle from ``x0`` until convergence or ``t_final``.

        The controller is called every control tick with the measured state; its command's
        ``input(t, x)`` (at the tick's time and measured state) is applied for the tick
        (guards and ``until`` are ignored, see ``envs.control``). Stops with ``converged`` once ``||x|| <= tol`` has held for
        ``convergence_hold`` seconds, ``timeout`` at ``t_final``, ``left_domain`` when the state
        leaves the model's domain, ``nan``, ``simulator_instability`` (a MuJoCo warning, named),
        ``controller_failure`` or ``interrupted``. Samples are one per control tick (thinned
        past ``envs.trajectory.SAMPLE_BUDGET``). ``monitor(t, x, u, phase)`` is called
        every tick (``u`` as applied); a :class:`~envs.trajectory.StopRun` it raises ends the run with its status.

        The loop does what ``environment.step`` does (``apply_action``, ``n_sub_steps`` physics
        steps, ``measure``) without dm_control's bookkeeping and observation dictionary, and
        keeps each sample as the lists and arrays that ``measure`` made fresh for it; the
        channels are stacked once at the end (``docs/benchmarks.md``: this is what made the
        closed loop cheap next to ``mj_step``).
        """
        sys = self.system
        x = self.reset(x0)
        phys = self.physics
        est = self.estimator
        vehicle = self.vehicle
        obstacles = self.obstacles
        if obstacles is not None:
            obstacles.reset()
        extras = est is not None or self.push is not None  # False: no optional channels
        push = self.push
        if push is not None:
            xfrc = phys._d.xfrc_applied
            root = phys.model.ptr.body(self.vehicle.root_body).id
        if est is not None:
            qpos = phys._qpos_list  # the encoders' reading of the last measurement
            est.reset(qpos, *self._root_pose())
            seen = est.state(vehicle, qpos)
            x_seen = np.array(seen)
            est_update, est_state = est.update, est.state
            rq = phys._root_qadr
        else:
            x_seen = x
        controller.reset(x_seen.copy(), t0)
        meta = dict(timestep=phys.model.opt.timestep, control_timestep=self.control_timestep,
                    wheels=list(self.vehicle.wheels), bodies=list(self.vehicle.pose_bodies),
                    tol=tol, convergence_hold=self.convergence_hold)
        samples = _Samples()
        if monitor is not None:
            attach_source(monitor, samples.source(sys, self.backend, phys, meta))
        dt = self.control_timestep
        m = sys.m
        n_sub = self.n_sub_steps
        hold = self.convergence_hold - 1e-12
        set_point = sys.set_point if np.any(sys.set_point) else None  # x - 0 is x, bit for bit
        set_list = None if set_point is None else set_point.tolist()
        near = 1e-9 * abs(tol)  # see the convergence check below
        in_domain = sys.in_domain if sys.domain else None  # None: the model holds on R^n
        # a reference point this close to the end of the ground has a wheel over the edge
        edge = self.physics.terrain.ground_half_width - GROUND_MARGIN
        ix, iy = sys.reference_point.position if math.isfinite(edge) else (0, 0)
        isfinite = math.isfinite
        t_last = t_final - 1e-9  # the tick at which the run ends by time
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
                # ||x - x_set|| in floats (for the convergence check below); a finite norm is
                # a finite state, so the components are checked only when it is not
                if set_list is None:
                    r = math.sqrt(sum(map(mul, xs, xs)))
                else:
                    e = list(map(sub, xs, set_list))
                    r = math.sqrt(sum(map(mul, e, e)))
                if not isfinite(r) and not all(map(isfinite, xs)):
                    status, reason = NAN, f"measured state {x.tolist()} is not finite at t = {t:.3f}"
                    break
                if in_domain is not None and not in_domain(xs):
                    status, reason = LEFT_DOMAIN, (f"state {np.round(x, 4).tolist()} left the "
                                                   f"domain of {sys.name} at t = {t:.3f}")
                    break
                if abs(xs[ix]) > edge or abs(xs[iy]) > edge:
                    status, reason = LEFT_DOMAIN, (
                        f"the vehicle reached the end of the ground at ({xs[ix]:.2f}, "
                        f"{xs[iy]:.2f}) m, t = {t:.3f} (the ground ends at +-"
                        f"{edge + GROUND_MARGIN:g} m)")
                    break
                # numpy's dot (which the convergence decision is defined by) may round the sum
                # of squares differently, so it decides when the norm is near the tolerance
                if abs(r - tol) <= near:
                    e = x if set_point is None else x - set_point
                    r = math.sqrt(e.dot(e))
                if r <= tol:
                    inside_since = t if inside_since is None else inside_since
                    if t - inside_since >= hold:
                        status, reason = CONVERGED, (f"||x|| <= {tol} held for "
                                                     f"{self.convergence_hold} s at t = {t:.3f}")
                        break
                else:
                    inside_since = None
                if t >= t_last:
                    break
                if est is not None:
                    seen = est_state(vehicle, qpos)  # a fresh list, kept by the sample
                    x_seen = np.array(seen)
                else:
                    x_seen = x
                try:
                    cmd = controller(t, x_seen.copy())
                except ControllerFailure as exc:
                    status, reason = CONTROLLER_FAILURE, str(exc)
                    break
                n_commands += 1
                phase, diag = cmd.phase, dict(cmd.diagnostics)
                u = cmd.input(t, x_seen)
                ul = u.tolist() if u.shape == (m,) else None
                # a finite sum is finite components (a sum can overflow: then one by one)
                if ul is None or (not isfinite(sum(ul)) and not all(map(isfinite, ul))):
                    status, reason = NAN, (f"controller input {np.ravel(u).tolist()} at t = {t:.3f} "
                                           f"is not a finite vector of length {m}")
                    break
                if push is not None:
                    f = push.force(t)
                    xfrc[root, 0], xfrc[root, 1] = f
                try:
                    phys._actuate(ul)
                    extra = None if extras is False else (
                        seen if est is not None else None,
                        est.covariance if est is not None else None,
                        f if push is not None else None)
                    samples.add(t, phys, phys._applied, phase, diag, extra)
                    last_t = t
                    if monitor is not None:  # the fresh lists of this tick's sample
                        monitor(t, xs, phys._applied, phase)
                    phys.step(n_sub)
                except control.PhysicsError as exc:
                    status, reason = SIMULATOR_INSTABILITY, f"at t = {t:.3f}: {exc}"
                    break
                phys.measure()
                if obstacles is not None:
                    obstacles.update(t + dt, phys._d)
                if est is not None:  # the root pose as _root_pose reads it
                    qpos = phys._qpos_list
                    est_update(qpos, qpos[rq], qpos[rq + 1], phys._yaw)
                k += 1
        except KeyboardInterrupt:
            status, reason = INTERRUPTED, "interrupted by the user (KeyboardInterrupt)"
        except StopRun as exc:
            status, reason = exc.status, exc.reason
        phys.action_applied = np.array(phys._applied)
        t_end = t0 + k * dt
        if last_t < t_end - 1e-12:  # the state reached at t_end (not after a failed step)
            extra = None if extras is False else (
                est.state(vehicle, phys._qpos.tolist()) if est is not None else None,
                est.covariance if est is not None else None,
                (0.0, 0.0) if push is not None else None)
            samples.add(t_end, phys, [0.0] * m, phase, diag, extra)
        if obstacles is not None:
            meta["scene"] = {"scene": self.scene.scene, "length": self.scene.length,
                             "width": self.scene.width, "curb_gap": self.scene.curb_gap,
                             **obstacles.summary()}
            if obstacles.collisions:
                t_touch, what = obstacles.first_touch
                status, reason = COLLISION, (f"{what} at t = {t_touch:.3f} "
                                             f"({obstacles.collisions} touches); the run ended "
                                             f"{status}: {reason}")
        tr = samples.trajectory(sys, self.backend, phys, status, reason, n_commands, meta)
        if push is not None:
            xfrc[root, :] = 0.0
            tr.meta["push"] = {f: getattr(push, f) for f in PUSH_OPTIONS}
        if est is not None:
            tr.meta["sensing"] = dict(
                mode=est.mode, seed=est.seed, fixes_used=est.fixes_used,
                fixes_rejected=est.fixes_rejected, gyro_bias=est.gyro_bias_true,
                nis_mean=float(np.mean(est.nis)) if est.nis else None,
                sensors={f: getattr(est.sensors, f) for f in est.sensors.__dataclass_fields__})
        return tr

    def _root_pose(self) -> tuple[float, float, float]:
        """The root body's ``(x, y)`` and unwrapped yaw at the last measurement (what the
        gyro and the absolute fixes measure)."""
        phys = self.physics
        a = phys._root_qadr
        return float(phys._qpos[a]), float(phys._qpos[a + 1]), phys._yaw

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
