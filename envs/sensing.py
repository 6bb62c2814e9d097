"""What a MuJoCo vehicle's controller sees: the true state, dead reckoning, or a fused estimate.

The feedback laws of the thesis are written for the measured state ``x``. On a real vehicle
``x`` is estimated, and this module gives the physics backend three ways to produce it
(``envs.make(vehicle, "mujoco", sensing=...)``):

``ideal``
    the true state read from the simulation (the default).
``odometry``
    dead reckoning of the reference point's pose ``(x, y, theta)`` from the encoders of the
    two wheels on the root axle and a yaw-rate gyro with bias and noise; joint angles
    (steering, hitch) from absolute joint encoders. The error grows without bound.
``fused``
    the same odometry as the process model of an extended Kalman filter whose state is the
    pose and the gyro bias, corrected by absolute pose fixes (motion capture, GNSS, a map)
    that arrive at a low rate, late and noisy; a fix whose innovation fails the chi-square
    gate is rejected.

Sensors (:class:`SensorModel`):

* wheel encoders: the wheel joint's angle quantised to ``wheel_counts`` per revolution; the
  distance travelled over a control tick is ``r (Delta phi_left + Delta phi_right) / 2``;
* joint encoders: steering and hitch joint angles quantised to ``joint_counts`` per revolution;
* gyro: a delta-angle output (MEMS inertial units integrate the rate internally at kHz rates):
  the true heading change over the tick plus ``b dt`` plus white noise of angle random walk
  ``gyro_arw`` [rad/sqrt(s)]; the bias ``b`` is drawn once per run from ``N(0, gyro_bias**2)``;
* fixes: the true pose at ``t_f = k fix_period`` plus Gaussian noise, delivered at
  ``t_f + fix_latency``; with probability ``outlier_probability`` a fix is displaced by
  ``outlier_offset`` in a random direction.

Two guards keep the estimate on the vehicle when the odometry is wrong: the two wheels are
checked against the gyro (a rigid axle's wheels differ by the turn; a wheel off uneven ground
spins on by its own inertia), and after ``relock_after`` fixes in a row fail the gate the
pose restarts from a fix (a filter misled beyond its gate would otherwise reject every later
fix).

The filter handles the latency by keeping the last ``fix_latency`` of predictions: a fix
measured at ``t_f`` updates the estimate stored for ``t_f``, and the ticks after it are
predicted again from their stored odometry. The per-tick arithmetic (encoders, gyro,
prediction, the history and its re-prediction) is compiled (:mod:`envs.sensing_kernel`); the
once-per-fix update is numpy's.

EKF (state ``s = (x, y, theta, b, k, beta)``: the pose, the gyro bias, the slip ratio ``k`` of
the travel over the encoders' distance and the side-slip ``beta``; one prediction per control
tick of length ``dt``, with encoder distance ``d`` and gyro delta-angle ``g``)::

    theta+ = theta + g - b dt,   m = theta + (g - b dt) / 2,
    travel along the heading a = (1 + k) d,  across it c = beta |d|,
    x+ = x + a cos m - c sin m,  y+ = y + a sin m + c cos m,  b+ = b, k+ = k, beta+ = beta,
    Q = G diag(sigma_d^2, sigma_g^2) G^T + diag(0, 0, 0, walks^2 dt) from
        sigma_d = odometry_scale |d| + quantisation, sigma_g = gyro_arw sqrt(dt), and the
        random walks of b, k and beta (gyro_bias_walk, slip_ratio_walk, side_slip_walk);
    fix z = (x, y, theta) + v,  v ~ N(0, R),  H = [I_3 0],
    innovation nu (heading in [-pi, pi)), S = H P H^T + R, accepted iff nu^T S^-1 nu <= gate.

The slip states are what a white travel noise cannot stand for: wheels that drive slip by a
ratio that holds for seconds (the encoders count more than the vehicle travels, more so uphill
and on low friction), and a vehicle on a cross slope or with scrubbing tyres creeps sideways
in proportion to its travel. Both are slowly varying biases of the odometry; as white noise
they would average out over the ticks, and the filter, sure of a pose the vehicle has left,
would weigh the fixes ever less. As states they are estimated from the fixes while the
vehicle moves (``k`` from the travel along the heading, ``beta`` across it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np

from envs.angles import wrap_angle

__all__ = ["SENSING", "SLIP_STATES_OFF", "SensorModel", "Estimator", "make_estimator",
           "odometry_wheels_driven", "pose_covariances", "estimation_errors"]

SENSING = ("ideal", "odometry", "fused")
"""The sensing modes of the physics backend."""


@dataclass(frozen=True)
class SensorModel:
    """The sensors of a vehicle and the absolute fixes (units SI; defaults: a small
    research vehicle with 4096-count wheel encoders, 14-bit joint encoders, a consumer MEMS
    gyro after a static bias calibration, and RTK-GNSS-class fixes with a dual-antenna
    heading).

    Attributes:
        wheel_counts: wheel encoder counts per revolution.
        joint_counts: steering and hitch encoder counts per revolution.
        gyro_arw: angle random walk of the gyro [rad/sqrt(s)].
        gyro_bias: standard deviation of the gyro's constant bias, drawn per run [rad/s].
        gyro_bias_walk: bias random walk the filter allows for [rad/s/sqrt(s)].
        odometry_scale: relative standard deviation of the encoder distance (wheel radius
            error and slip) the filter allows for, tick by tick.
        slip_ratio: standard deviation of the slip ratio ``k`` at the start (the travel is
            ``(1 + k)`` times the encoders' distance).
        slip_ratio_walk: random walk of ``k`` [1/sqrt(s)].
        side_slip: standard deviation of the side-slip ``beta`` at the start (the sideways
            travel per unit of encoder distance).
        side_slip_walk: random walk of ``beta`` [1/sqrt(s)].
        fix_period: time between absolute fixes [s].
        fix_latency: age of a fix when it arrives [s] (a multiple of the control tick).
        fix_position_sigma: noise of a fix's position [m].
        fix_heading_sigma: noise of a fix's heading [rad].
        outlier_probability: probability that a fix is displaced by ``outlier_offset``.
        outlier_offset: displacement of an outlier fix [m].
        gate: chi-square bound (3 degrees of freedom) on a fix's normalised innovation;
            the default is the 0.999 quantile.
        relock_after: this many consecutive fixes failing the gate mean that the estimate,
            not the fixes, is wrong (the odometry misled it beyond the gate): the pose is
            re-initialised from the next fix that fails the gate, as from the first fix of a
            run (``0``: never). A consistent filter fails the gate with probability 0.001 per
            fix, so ``relock_after`` failures in a row are not noise; an outlier fix
            (``outlier_probability``) is followed by good fixes, which pass the gate.
        wheel_consistency: disagreement of the two odometry wheels with the gyro over a
            tick, in encoder counts, beyond which a wheel is taken not to roll on the ground
            (``0``: never; quantisation alone gives at most 2 counts, the gyro's noise over a
            tick far less than one on these tracks).
    """

    wheel_counts: int = 4096
    joint_counts: int = 16384
    gyro_arw: float = 2.5e-4
    gyro_bias: float = 1e-3
    gyro_bias_walk: float = 1e-5
    odometry_scale: float = 0.01
    slip_ratio: float = 0.02
    slip_ratio_walk: float = 0.005
    side_slip: float = 0.01
    side_slip_walk: float = 0.001
    fix_period: float = 0.2
    fix_latency: float = 0.1
    fix_position_sigma: float = 0.02
    fix_heading_sigma: float = 0.0175
    outlier_probability: float = 0.0
    outlier_offset: float = 1.0
    gate: float = 16.27
    relock_after: int = 5
    wheel_consistency: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"sensor parameter {f.name} must be a finite number, got {v!r}")
        if int(self.relock_after) != self.relock_after or self.relock_after < 0:
            raise ValueError(f"sensor parameter relock_after must be an integer >= 0, got "
                             f"{self.relock_after!r}")
        for name in ("wheel_counts", "joint_counts"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"sensor parameter {name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("gyro_arw", "gyro_bias", "gyro_bias_walk", "odometry_scale",
                     "slip_ratio", "slip_ratio_walk", "side_slip", "side_slip_walk",
                     "fix_latency", "outlier_offset", "wheel_consistency"):
            if getattr(self, name) < 0:
                raise ValueError(f"sensor parameter {name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("fix_period", "fix_position_sigma", "fix_heading_sigma", "gate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"sensor parameter {name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.outlier_probability <= 1.0:
            raise ValueError(f"sensor parameter outlier_probability must be in [0, 1], got "
                             f"{self.outlier_probability!r}")


_NOISE_BLOCK = 256
"""Noise draws per call of a generator: the gyro's one per tick, the fixes' three per fix."""


def _quantise(angle: float, counts: int) -> float:
    step = 2.0 * math.pi / counts
    return step * math.floor(angle / step)


@dataclass
class Estimator:
    """The state estimate of one run (see module): ``reset`` at the start, ``update`` once per
    control tick with the true simulation quantities it measures.

    Args:
        mode: ``"odometry"`` or ``"fused"``.
        sensors: the sensor model.
        dt: control tick [s].
        wheel_qadr: ``qpos`` addresses of the two odometry wheels' joints.
        wheel_radius: radii of those wheels [m].
        joint_qadr: ``qpos`` addresses of the joints read by absolute encoders.
        seed: seed of the sensor noise.
        track: lateral offset [m] of the first odometry wheel from the second (positive:
            the first is on the left), or 0: no check of the wheels against the gyro.
    """

    mode: str
    sensors: SensorModel
    dt: float
    wheel_qadr: tuple[int, int]
    wheel_radius: tuple[float, float]
    joint_qadr: tuple[int, ...]
    seed: int = 0
    track: float = 0.0
    fixes_used: int = 0
    fixes_rejected: int = 0
    relocks: int = 0
    nis: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.mode not in ("odometry", "fused"):
            raise ValueError(f"an estimator's mode is odometry or fused, got {self.mode!r}")
        c = self.sensors
        self._lag = round(c.fix_latency / self.dt)
        if abs(self._lag * self.dt - c.fix_latency) > 1e-9:
            raise ValueError(f"fix_latency {c.fix_latency} must be a multiple of the control "
                             f"tick {self.dt}")
        self._every = max(1, round(c.fix_period / self.dt))
        self._r_diag = (c.fix_position_sigma ** 2, c.fix_position_sigma ** 2,
                        c.fix_heading_sigma ** 2)
        self._R = np.diag(self._r_diag)
        self._r_sqrt = tuple(math.sqrt(v) for v in self._r_diag)
        # per-tick constants of the prediction (envs.sensing_kernel)
        quant = (2.0 * math.pi / c.wheel_counts) * max(self.wheel_radius) / math.sqrt(6.0)
        consistency = c.wheel_consistency * (2.0 * math.pi / c.wheel_counts) \
            * max(self.wheel_radius)
        self._constants = dict(
            dt=self.dt, wheel_step=2.0 * math.pi / c.wheel_counts,  # as _quantise's step
            radius0=self.wheel_radius[0], radius1=self.wheel_radius[1],
            arw_tick=c.gyro_arw * math.sqrt(self.dt), half_track=0.5 * self.track,
            consistency=consistency, check_wheels=float(bool(self.track and consistency)),
            odometry_scale=c.odometry_scale, quantisation=quant, sg2=c.gyro_arw ** 2 * self.dt,
            walk_b=c.gyro_bias_walk ** 2 * self.dt, walk_k=c.slip_ratio_walk ** 2 * self.dt,
            walk_beta=c.side_slip_walk ** 2 * self.dt)  # b, k, beta per tick
        self._joint_step = 2.0 * math.pi / c.joint_counts
        self._fused = self.mode == "fused"
        self._streams: tuple | None = None  # the noise streams of the seed (reset)

    # -- run ---------------------------------------------------------------------------------
    def reset(self, qpos: Sequence[float], x: float, y: float, yaw: float) -> None:
        """Start from the true pose (``odometry``: a surveyed start) or from a first fix of it
        (``fused``), with the encoders' first readings."""
        c = self.sensors
        # one stream per noise source, so that changing one sensor leaves the others' draws
        key = (self.seed, c.gyro_bias)
        if self._streams is None or self._streams[0] != key:  # the same for every run
            bias, gyro, fixes = np.random.SeedSequence(self.seed).spawn(3)
            drawn = float(np.random.default_rng(bias).normal(0.0, c.gyro_bias))
            self._streams = (key, gyro, fixes, drawn)
        _, gyro, fixes, self._bias = self._streams
        self._gyro_rng = np.random.default_rng(gyro)
        # drawn in blocks: the same stream as one draw per tick, without a call per tick
        self._gyro_noise: list[float] = []
        self._rng = np.random.default_rng(fixes)
        self._fix_noise: list[float] = []
        from envs import sensing_kernel as kernel  # numba, only where a run estimates

        self._tick, self._repredict = kernel.tick, kernel.repredict
        self._c = kernel.constants(**self._constants, bias_tick=self._bias * self.dt)
        s = np.array([x, y, yaw, 0.0, 0.0, 0.0])
        if self.mode == "fused":  # the start is known from a first fix
            P = np.diag([*np.diag(self._R), c.gyro_bias ** 2, c.slip_ratio ** 2,
                         c.side_slip ** 2])
            s[:3] += self._rng.standard_normal(3) * np.sqrt(np.diag(self._R))
        else:  # dead reckoning from a surveyed start (no fix ever tells the slip)
            P = np.diag([1e-12, 1e-12, 1e-12, c.gyro_bias ** 2, c.slip_ratio ** 2,
                         c.side_slip ** 2])
        st = self._st = np.empty(kernel.STATE_SIZE)
        st[kernel.S:kernel.P], st[kernel.P:kernel.WHEELS] = s, P.ravel()
        st[kernel.WHEELS:kernel.YAW] = self._read_wheels(qpos)
        st[kernel.YAW] = yaw
        # the last fix_latency of ticks (row k mod (lag + 1) for tick k): the estimate after
        # each, its odometry (d, g, extra travel uncertainty) and the true pose
        self._hist = np.zeros((self._lag + 1, kernel.ROW_SIZE))
        self._hist[0, :kernel.WHEELS] = st[:kernel.WHEELS]
        self._hist[0, kernel.POSE:] = (x, y, yaw)
        self._k = 0
        self._next_fix = self._lag + self._every  # the tick the first fix arrives at
        self.fixes_used = self.fixes_rejected = self.relocks = 0
        self._failed_in_row = 0
        self.nis = []

    def update(self, qpos: Sequence[float], x: float, y: float, yaw: float) -> None:
        """One control tick: read the encoders and the gyro, predict; deliver a fix if one
        arrives now. ``x, y, yaw`` are the true pose (the gyro and the fixes measure it).

        The reference point's travel ``d`` over the tick comes from the two wheels' travels
        ``d0, d1`` and the gyro's ``g``. On a rigid axle the wheels' travels differ by the
        turn, ``d1 - d0 = track * g`` (``track`` the first wheel's lateral offset from the
        second), and each wheel with the turn gives the axle's travel: ``d0 + track g / 2``
        and ``d1 - track g / 2``, whose mean is the usual ``(d0 + d1) / 2``. Where they
        disagree by more than ``wheel_consistency`` encoder counts, a wheel is not rolling on
        the ground (lifted by uneven ground, or skidding): a free wheel keeps turning by its
        own inertia, so the wheel that turned less is taken, and half the disagreement is
        added to the travel's standard deviation so that the fixes, not the odometry, carry
        the estimate.
        """
        noise = self._gyro_noise
        if not noise:
            noise = self._gyro_noise = self._gyro_rng.standard_normal(_NOISE_BLOCK).tolist()[::-1]
        a0, a1 = self.wheel_qadr
        self._k = k = self._k + 1
        if self._fused:  # the tick kept in the history the late fixes need
            self._tick(self._st, self._c, self._hist, k % (self._lag + 1), qpos[a0], qpos[a1],
                       yaw, noise.pop(), x, y)
            if k == self._next_fix:
                self._next_fix = k + self._every
                self._fix()
        else:
            self._tick(self._st, self._c, self._hist, -1, qpos[a0], qpos[a1], yaw, noise.pop(),
                       x, y)

    def state(self, vehicle: Any, qpos: Sequence[float]) -> list[float]:
        """The estimated kinematic state: the estimated pose with the joint angles of the
        quantised joint encoders (through the vehicle's own ``read_state``)."""
        q = qpos
        if self.joint_qadr:
            q = list(qpos)
            step = self._joint_step
            for a in self.joint_qadr:  # as _quantise
                q[a] = step * math.floor(q[a] / step)
        x, y, th = self._st[:3].tolist()
        return vehicle.read_state(q, x, y, th)

    @property
    def s(self) -> np.ndarray:
        """The estimate ``(x, y, theta, b, k, beta)``."""
        return self._st[:6].copy()

    @property
    def P(self) -> np.ndarray:
        """(6, 6) covariance of the estimate."""
        return self._st[6:42].reshape(6, 6).copy()

    @property
    def covariance(self) -> np.ndarray:
        """The (6, 6) covariance of the estimate, row-major (36 floats, a fresh array; its pose
        block: :func:`pose_covariances`)."""
        return self._st[6:42].copy()

    @property
    def pose_covariance(self) -> tuple[float, ...]:
        """The covariance of the estimated ``(x, y, theta)``, row-major (9 floats)."""
        P = self._st[6:42].tolist()
        return tuple(P[0:3] + P[6:9] + P[12:15])

    @property
    def gyro_bias_true(self) -> float:
        """The run's drawn gyro bias [rad/s]."""
        return self._bias

    # -- filter ------------------------------------------------------------------------------
    def _read_wheels(self, qpos: Sequence[float]) -> tuple[float, float]:
        n = self.sensors.wheel_counts
        return (_quantise(qpos[self.wheel_qadr[0]], n), _quantise(qpos[self.wheel_qadr[1]], n))

    def _update_row(self, row: np.ndarray, nu: Sequence[float], Si: np.ndarray) -> None:
        """The Kalman update, in place, of the estimate ``s`` (``row[0:6]``) and its covariance
        ``P`` (``row[6:42]``) by the innovation ``nu`` (``Si = S^-1``): ``K = P H^T S^-1`` and
        the Joseph form ``(I - K H) P (I - K H)^T + K R K^T``."""
        Pm = row[6:42].reshape(6, 6)
        K = Pm[:, :3] @ Si
        s = row[0:6] + K @ np.asarray(nu)
        A = np.eye(6)
        A[:, :3] -= K
        P = A @ Pm @ A.T + (K * self._r_diag) @ K.T
        row[0:6], row[6:42] = s, P.ravel()

    def _fix(self) -> None:
        """Update the estimate of ``fix_latency`` ago with a fix of the pose then, and predict
        the ticks since again (:func:`envs.sensing_kernel.repredict`)."""
        c = self.sensors
        oldest = (self._k + 1) % (self._lag + 1)  # the row of the tick lag ticks ago
        row = self._hist[oldest]
        tx, ty, tyaw = row[45:48].tolist()
        if c.outlier_probability > 0:  # the stream interleaves the outliers' draws
            n0, n1, n2 = self._rng.standard_normal(3).tolist()
        else:  # in blocks, as the gyro noise: the same stream as three draws per fix
            noise = self._fix_noise
            if not noise:
                noise = self._fix_noise = self._rng.standard_normal(
                    3 * _NOISE_BLOCK).tolist()[::-1]
            n0, n1, n2 = noise.pop(), noise.pop(), noise.pop()
        q0, q1, q2 = self._r_sqrt
        z0, z1, z2 = tx + n0 * q0, ty + n1 * q1, tyaw + n2 * q2
        if c.outlier_probability > 0 and self._rng.random() < c.outlier_probability:
            a = self._rng.uniform(-math.pi, math.pi)
            z0 += c.outlier_offset * math.cos(a)
            z1 += c.outlier_offset * math.sin(a)
        s, P = row[0:6].tolist(), row[6:42].tolist()
        nu = (z0 - s[0], z1 - s[1], wrap_angle(z2 - s[2]))
        R = self._r_diag
        # S = H P H^T + R (3 x 3, symmetric) and its inverse by cofactors
        Si = np.array(_inverse3([[P[0] + R[0], P[1], P[2]], [P[6], P[7] + R[1], P[8]],
                                 [P[12], P[13], P[14] + R[2]]]))
        v = np.asarray(nu)
        nis = float(v @ Si @ v)
        self.nis.append(nis)
        if nis > c.gate:
            self.fixes_rejected += 1
            self._failed_in_row += 1
            if not (c.relock_after and self._failed_in_row > c.relock_after):
                return
            # Lost: the estimate of the fix's time restarts from the fix, as the run's start
            # does from its first fix (the bias and slip estimates and their covariance are
            # kept).
            self.relocks += 1
            self._failed_in_row = 0
            row[0:6] = [z0, z1, s[2] + nu[2], *s[3:]]  # heading unwrapped
            row[6:42] = [R[0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, R[1], 0.0, 0.0, 0.0, 0.0,
                         0.0, 0.0, R[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *P[21:24],
                         0.0, 0.0, 0.0, *P[27:30], 0.0, 0.0, 0.0, *P[33:36]]
        else:
            self._failed_in_row = 0
            self.fixes_used += 1
            self._update_row(row, nu, Si)
        self._repredict(self._st, self._c, self._hist, oldest)


def _inverse3(S: list[list[float]]) -> list[list[float]]:
    """The inverse of a 3 x 3 matrix by cofactors."""
    (a, b, c), (d, e, f), (g, h, i) = S
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    return [[A / det, -(b * i - c * h) / det, (b * f - c * e) / det],
            [B / det, (a * i - c * g) / det, -(a * f - c * d) / det],
            [C / det, -(a * h - b * g) / det, (a * e - b * d) / det]]


def _spin_joint(model: Any, body: Any) -> int:
    """The id of a wheel body's spin joint: its one hinge (a suspension adds a slide joint to
    the same body)."""
    import mujoco  # only the physics backend builds estimators

    first, count = int(body.jntadr[0]), int(body.jntnum[0])
    hinges = [j for j in range(first, first + count)
              if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if len(hinges) != 1:
        raise ValueError(f"wheel body {body.name!r} must have exactly one hinge (its spin), "
                         f"has {len(hinges)}")
    return hinges[0]


SLIP_STATES_OFF = {"slip_ratio": 0.0, "slip_ratio_walk": 0.0, "side_slip": 0.0,
                   "side_slip_walk": 0.0}
"""The sensor parameters that hold the filter's slip states at zero: the default of odometry
on undriven wheels, whose slip the tick-by-tick travel noise covers (docs/sensing.md)."""


def odometry_wheels_driven(vehicle: Any) -> bool:
    """Whether the vehicle's odometry wheels are driven (each has a ``<wheel>_drive`` joint)."""
    return all(f"{w}_drive" in vehicle.drive_joints for w in vehicle.odometry_wheels)


def make_estimator(mode: str, vehicle: Any, model: Any, dt: float,
                   sensors: SensorModel | Mapping[str, float] | None = None,
                   seed: int = 0) -> Estimator | None:
    """The estimator of ``mode`` for ``vehicle`` (``None`` for ``ideal``); ``sensors``
    overrides :class:`SensorModel` fields by name. On a vehicle whose odometry wheels roll
    undriven the slip states are off (:data:`SLIP_STATES_OFF`) unless ``sensors`` sets them."""
    if mode not in SENSING:
        raise ValueError(f"unknown sensing {mode!r}; valid: {', '.join(SENSING)}")
    if mode == "ideal":
        return None
    if not isinstance(sensors, SensorModel):
        sensors = dict(sensors or {})
        valid = [f.name for f in fields(SensorModel)]
        unknown = sorted(set(sensors) - set(valid))
        if unknown:
            raise ValueError(f"unknown sensor parameter(s) {', '.join(unknown)}; valid: "
                             f"{', '.join(valid)}")
        if not odometry_wheels_driven(vehicle):
            sensors = {**SLIP_STATES_OFF, **sensors}
        sensors = SensorModel(**sensors)
    qadr, radius, lateral = [], [], []
    for w in vehicle.odometry_wheels:
        body = model.body(f"{w}_wheel")
        qadr.append(int(model.jnt_qposadr[_spin_joint(model, body)]))
        radius.append(vehicle.radius[w])
        lateral.append(float(model.body_pos[body.id][1]))
    joints = [vehicle.qadr[j] for j in (*vehicle.steer_joints, *vehicle._extra_joints())]
    return Estimator(mode, sensors, dt, (qadr[0], qadr[1]), (radius[0], radius[1]),
                     tuple(joints), seed=int(seed), track=lateral[0] - lateral[1])


def pose_covariances(covariances: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
    """(N, 3, 3): the covariances of the estimated ``(x, y, theta)`` in N covariances of the
    estimate (n x n floats each, row-major, as :attr:`Estimator.covariance`)."""
    c = np.asarray(covariances, dtype=float)
    n = math.isqrt(c.shape[-1])
    return c.reshape(-1, n, n)[:, :3, :3].copy()


def estimation_errors(traj: Any, system: Any) -> dict[str, float] | None:
    """How far the estimate the controller saw was from the truth over a run: the largest and
    final position error [m] and heading error [rad] of the reference point, and the mean
    normalised estimation error squared of the pose, ``e^T P^-1 e`` (3 for a consistent
    filter). ``None`` for a run without an estimate (``ideal`` sensing, the ideal model)."""
    if "estimate" not in traj.channels or len(traj) == 0:
        return None
    ref = system.reference_point
    idx = [ref.position[0], ref.position[1], ref.heading]
    e = traj.channels["estimate"][:, idx] - traj.x[:, idx]
    e[:, 2] = np.remainder(e[:, 2] + math.pi, 2.0 * math.pi) - math.pi
    pos = np.hypot(e[:, 0], e[:, 1])
    P = traj.channels["estimate_covariance"]
    nees = np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e)
    return {"position_error_max": float(pos.max()), "position_error_final": float(pos[-1]),
            "heading_error_max": float(np.abs(e[:, 2]).max()),
            "heading_error_final": float(abs(e[-1, 2])), "nees_mean": float(nees.mean())}
