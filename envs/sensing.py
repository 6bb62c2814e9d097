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
predicted again from their stored odometry.

EKF (state ``s = (x, y, theta, b)``; one prediction per control tick of length ``dt``, with
distance ``d`` and gyro delta-angle ``g``)::

    theta+ = theta + g - b dt,   m = theta + (g - b dt) / 2,
    x+ = x + d cos m,  y+ = y + d sin m,  b+ = b,
    Q = diag(.) from sigma_d = odometry_scale |d| + quantisation, sigma_g = gyro_arw sqrt(dt),
        and the bias random walk gyro_bias_walk sqrt(dt);
    fix z = (x, y, theta) + v,  v ~ N(0, R),  H = [I_3 0],
    innovation nu (heading in [-pi, pi)), S = H P H^T + R, accepted iff nu^T S^-1 nu <= gate.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from itertools import islice
from typing import Any, Mapping, Sequence

import numpy as np

from envs.angles import wrap_angle

__all__ = ["SENSING", "SensorModel", "Estimator", "make_estimator", "pose_covariances",
           "estimation_errors"]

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
            error and slip) the filter allows for.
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
        # per-tick constants of the prediction
        self._quant = (2.0 * math.pi / c.wheel_counts) * max(self.wheel_radius) / math.sqrt(6.0)
        self._sg2 = c.gyro_arw ** 2 * self.dt
        self._walk2 = c.gyro_bias_walk ** 2 * self.dt
        self._arw_tick = c.gyro_arw * math.sqrt(self.dt)
        self._consistency = c.wheel_consistency * (2.0 * math.pi / c.wheel_counts) \
            * max(self.wheel_radius)
        self._check_wheels = bool(self.track and self._consistency)
        self._half_track = 0.5 * self.track
        self._scale = c.odometry_scale
        self._wheel_step = 2.0 * math.pi / c.wheel_counts  # as _quantise's step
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
        self._bias_tick = self._bias * self.dt
        self._wheels = self._read_wheels(qpos)
        self._yaw_true = yaw
        s = np.array([x, y, yaw, 0.0])
        if self.mode == "fused":  # the start is known from a first fix
            P = np.diag([*np.diag(self._R), c.gyro_bias ** 2])
            s[:3] += self._rng.standard_normal(3) * np.sqrt(np.diag(self._R))
        else:  # dead reckoning from a surveyed start
            P = np.diag([1e-12, 1e-12, 1e-12, c.gyro_bias ** 2])
        self._s, self._P = tuple(s.tolist()), tuple(P.ravel().tolist())
        # the last fix_latency of ticks: their odometry (d, g, extra travel uncertainty, true
        # pose) and the estimate (s, P) after each (P row-major, 4 x 4)
        self._odometry: deque[tuple] = deque([(0.0, 0.0, 0.0, (x, y, yaw))],
                                             maxlen=self._lag + 1)
        self._estimates: deque[tuple] = deque([(self._s, self._P)], maxlen=self._lag + 1)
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
        # one tick in one call: the wheel encoders (as _quantise), the gyro, the travel
        step = self._wheel_step
        a0, a1 = self.wheel_qadr
        e0, e1 = step * math.floor(qpos[a0] / step), step * math.floor(qpos[a1] / step)
        (r0, r1), (w0, w1) = self.wheel_radius, self._wheels
        d0, d1 = r0 * (e0 - w0), r1 * (e1 - w1)
        self._wheels = (e0, e1)
        noise = self._gyro_noise
        if not noise:
            noise = self._gyro_noise = self._gyro_rng.standard_normal(_NOISE_BLOCK).tolist()[::-1]
        g = (yaw - self._yaw_true) + self._bias_tick + self._arw_tick * noise.pop()
        self._yaw_true = yaw
        extra = 0.0
        if self._check_wheels:
            c0 = d0 + self._half_track * g
            c1 = d1 - self._half_track * g
            gap = abs(c0 - c1)
            if gap <= self._consistency:
                d = 0.5 * (d0 + d1)
            else:
                d, extra = (c0 if abs(c0) < abs(c1) else c1), 0.5 * gap
        else:
            d = 0.5 * (d0 + d1)
        self._s, self._P = s, P = self._predict(self._s, self._P, d, g, extra)
        if self._fused:  # the history the late fixes need
            self._odometry.append((d, g, extra, (x, y, yaw)))
            self._estimates.append((s, P))
            self._k = k = self._k + 1
            if k == self._next_fix:
                self._next_fix = k + self._every
                self._fix()
        else:
            self._k += 1

    def state(self, vehicle: Any, qpos: Sequence[float]) -> list[float]:
        """The estimated kinematic state: the estimated pose with the joint angles of the
        quantised joint encoders (through the vehicle's own ``read_state``)."""
        q = qpos
        if self.joint_qadr:
            q = list(qpos)
            step = self._joint_step
            for a in self.joint_qadr:  # as _quantise
                q[a] = step * math.floor(q[a] / step)
        s = self._s
        return vehicle.read_state(q, s[0], s[1], s[2])

    @property
    def s(self) -> np.ndarray:
        """The estimate ``(x, y, theta, b)``."""
        return np.array(self._s)

    @property
    def P(self) -> np.ndarray:
        """(4, 4) covariance of the estimate."""
        return np.array(self._P).reshape(4, 4)

    @property
    def covariance(self) -> tuple[float, ...]:
        """The (4, 4) covariance of the estimate, row-major (16 floats; its pose block:
        :func:`pose_covariances`)."""
        return self._P

    @property
    def pose_covariance(self) -> tuple[float, ...]:
        """The covariance of the estimated ``(x, y, theta)``, row-major (9 floats)."""
        P = self._P
        return P[0:3] + P[4:7] + P[8:11]

    @property
    def gyro_bias_true(self) -> float:
        """The run's drawn gyro bias [rad/s]."""
        return self._bias

    # -- filter ------------------------------------------------------------------------------
    def _read_wheels(self, qpos: Sequence[float]) -> tuple[float, float]:
        n = self.sensors.wheel_counts
        return (_quantise(qpos[self.wheel_qadr[0]], n), _quantise(qpos[self.wheel_qadr[1]], n))

    def _predict(self, s: tuple[float, ...], P: tuple[float, ...], d: float, g: float,
                 extra: float = 0.0) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One EKF prediction (module docstring) in plain floats: ``F P F^T + Q`` written out
        for the symmetric ``P`` and ``F = I + E``, whose only off-diagonal entries are
        ``F02, F03, F12, F13, F23``; ``Q = G diag(sd^2, sg^2) G^T`` with
        ``G = [[cos m, -d sin m / 2], [sin m, d cos m / 2], [0, 1], [0, 0]]`` (travel noise:
        encoder scale and slip plus quantisation; gyro random walk) and the bias walk."""
        dt = self.dt
        x, y, th, b = s
        p00, p01, p02, p03, _, p11, p12, p13, _, _, p22, p23, _, _, _, p33 = P
        turn = g - b * dt
        m = th + 0.5 * turn
        cm, sm = math.cos(m), math.sin(m)
        dc, ds = d * cm, d * sm
        s = (x + dc, y + ds, th + turn, b)
        # G[0][1] = -hs, G[1][1] = h1; the products with a negated factor are the negated
        # products (IEEE rounding is symmetric), so each entry is computed as written above
        hd = 0.5 * d
        hs, h1 = hd * sm, hd * cm
        a0, b0 = -ds, hs * dt  # F02, F03
        a1, b1 = dc, -(h1 * dt)  # F12, F13
        # u_j = P f_j (f_j the rows of F)
        # ((P f_0)_1 is not needed: M_01 is f_0 . u_1)
        u00 = p00 + a0 * p02 + b0 * p03
        u02, u03 = p02 + a0 * p22 + b0 * p23, p03 + a0 * p23 + b0 * p33
        u11 = p11 + a1 * p12 + b1 * p13
        u12, u13 = p12 + a1 * p22 + b1 * p23, p13 + a1 * p23 + b1 * p33
        u20, u21 = p02 - dt * p03, p12 - dt * p13
        u22, u23 = p22 - dt * p23, p23 - dt * p33
        u10 = p01 + a1 * p02 + b1 * p03
        # M_ij = f_i . u_j; M_03 = u03, M_13 = u13 and M_23 = u23 (the last row of F is e_3)
        m00 = u00 + a0 * u02 + b0 * u03
        m01 = u10 + a0 * u12 + b0 * u13
        m02 = u20 + a0 * u22 + b0 * u23
        m11 = u11 + a1 * u12 + b1 * u13
        m12 = u21 + a1 * u22 + b1 * u23
        m22 = u22 - dt * u23
        sd = self._scale * abs(d) + self._quant + extra
        sd2, sg2 = sd * sd, self._sg2
        sgs = sg2 * hs
        m00 += sd2 * cm * cm + sgs * hs
        m01 += sd2 * cm * sm - sgs * h1
        m11 += sd2 * sm * sm + sg2 * h1 * h1
        m02 -= sgs
        m12 += sg2 * h1
        m22 += sg2
        return s, (m00, m01, m02, u03, m01, m11, m12, u13, m02, m12, m22, u23,
                   u03, u13, u23, p33 + self._walk2)

    def _updated(self, s: tuple[float, ...], P: tuple[float, ...], nu: Sequence[float],
                 Si: list[list[float]]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The Kalman update of ``(s, P)`` by the innovation ``nu`` (``Si = S^-1``):
        ``K = P H^T S^-1`` (4 x 3), ``s + K nu`` and the Joseph form
        ``(I - K H) P (I - K H)^T + K R K^T``, in plain floats in the order of operations of
        the matrix products."""
        R0, R1, R2 = self._r_diag
        nu0, nu1, nu2 = nu
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = Si
        x0, x1, x2, x3 = s
        (p00, p01, p02, p03, p10, p11, p12, p13, p20, p21, p22, p23,
         p30, p31, p32, p33) = P
        # K = P H^T S^-1: row i from P's row i, first three columns
        k00 = p00 * a00 + p01 * a10 + p02 * a20
        k01 = p00 * a01 + p01 * a11 + p02 * a21
        k02 = p00 * a02 + p01 * a12 + p02 * a22
        k10 = p10 * a00 + p11 * a10 + p12 * a20
        k11 = p10 * a01 + p11 * a11 + p12 * a21
        k12 = p10 * a02 + p11 * a12 + p12 * a22
        k20 = p20 * a00 + p21 * a10 + p22 * a20
        k21 = p20 * a01 + p21 * a11 + p22 * a21
        k22 = p20 * a02 + p21 * a12 + p22 * a22
        k30 = p30 * a00 + p31 * a10 + p32 * a20
        k31 = p30 * a01 + p31 * a11 + p32 * a21
        k32 = p30 * a02 + p31 * a12 + p32 * a22
        s = (x0 + (k00 * nu0 + k01 * nu1 + k02 * nu2),
             x1 + (k10 * nu0 + k11 * nu1 + k12 * nu2),
             x2 + (k20 * nu0 + k21 * nu1 + k22 * nu2),
             x3 + (k30 * nu0 + k31 * nu1 + k32 * nu2))
        # I - K H: rows (i0, i1, i2) with a fourth column of 0 (1 in the last row); the
        # products with those exact zeros and ones are left out of the sums below, which
        # leaves every sum's value as it is
        i00, i01, i02 = 1.0 - k00, 0.0 - k01, 0.0 - k02
        i10, i11, i12 = 0.0 - k10, 1.0 - k11, 0.0 - k12
        i20, i21, i22 = 0.0 - k20, 0.0 - k21, 1.0 - k22
        i30, i31, i32 = 0.0 - k30, 0.0 - k31, 0.0 - k32
        # A = (I - K H) P
        A00 = i00 * p00 + i01 * p10 + i02 * p20
        A01 = i00 * p01 + i01 * p11 + i02 * p21
        A02 = i00 * p02 + i01 * p12 + i02 * p22
        A03 = i00 * p03 + i01 * p13 + i02 * p23
        A10 = i10 * p00 + i11 * p10 + i12 * p20
        A11 = i10 * p01 + i11 * p11 + i12 * p21
        A12 = i10 * p02 + i11 * p12 + i12 * p22
        A13 = i10 * p03 + i11 * p13 + i12 * p23
        A20 = i20 * p00 + i21 * p10 + i22 * p20
        A21 = i20 * p01 + i21 * p11 + i22 * p21
        A22 = i20 * p02 + i21 * p12 + i22 * p22
        A23 = i20 * p03 + i21 * p13 + i22 * p23
        A30 = i30 * p00 + i31 * p10 + i32 * p20 + p30
        A31 = i30 * p01 + i31 * p11 + i32 * p21 + p31
        A32 = i30 * p02 + i31 * p12 + i32 * p22 + p32
        A33 = i30 * p03 + i31 * p13 + i32 * p23 + p33
        # (I - K H) P (I - K H)^T + K R K^T, entry by entry (c: the rows of K R)
        c0, c1, c2 = k00 * R0, k01 * R1, k02 * R2
        m00 = (A00 * i00 + A01 * i01 + A02 * i02) + (c0 * k00 + c1 * k01 + c2 * k02)
        m01 = (A00 * i10 + A01 * i11 + A02 * i12) + (c0 * k10 + c1 * k11 + c2 * k12)
        m02 = (A00 * i20 + A01 * i21 + A02 * i22) + (c0 * k20 + c1 * k21 + c2 * k22)
        m03 = (A00 * i30 + A01 * i31 + A02 * i32 + A03) + (c0 * k30 + c1 * k31 + c2 * k32)
        c0, c1, c2 = k10 * R0, k11 * R1, k12 * R2
        m10 = (A10 * i00 + A11 * i01 + A12 * i02) + (c0 * k00 + c1 * k01 + c2 * k02)
        m11 = (A10 * i10 + A11 * i11 + A12 * i12) + (c0 * k10 + c1 * k11 + c2 * k12)
        m12 = (A10 * i20 + A11 * i21 + A12 * i22) + (c0 * k20 + c1 * k21 + c2 * k22)
        m13 = (A10 * i30 + A11 * i31 + A12 * i32 + A13) + (c0 * k30 + c1 * k31 + c2 * k32)
        c0, c1, c2 = k20 * R0, k21 * R1, k22 * R2
        m20 = (A20 * i00 + A21 * i01 + A22 * i02) + (c0 * k00 + c1 * k01 + c2 * k02)
        m21 = (A20 * i10 + A21 * i11 + A22 * i12) + (c0 * k10 + c1 * k11 + c2 * k12)
        m22 = (A20 * i20 + A21 * i21 + A22 * i22) + (c0 * k20 + c1 * k21 + c2 * k22)
        m23 = (A20 * i30 + A21 * i31 + A22 * i32 + A23) + (c0 * k30 + c1 * k31 + c2 * k32)
        c0, c1, c2 = k30 * R0, k31 * R1, k32 * R2
        m30 = (A30 * i00 + A31 * i01 + A32 * i02) + (c0 * k00 + c1 * k01 + c2 * k02)
        m31 = (A30 * i10 + A31 * i11 + A32 * i12) + (c0 * k10 + c1 * k11 + c2 * k12)
        m32 = (A30 * i20 + A31 * i21 + A32 * i22) + (c0 * k20 + c1 * k21 + c2 * k22)
        m33 = (A30 * i30 + A31 * i31 + A32 * i32 + A33) + (c0 * k30 + c1 * k31 + c2 * k32)
        return s, (m00, m01, m02, m03, m10, m11, m12, m13,
                   m20, m21, m22, m23, m30, m31, m32, m33)

    def _fix(self) -> None:
        """Update the estimate of ``fix_latency`` ago with a fix of the pose then, and predict
        the ticks since again."""
        c = self.sensors
        tx, ty, tyaw = self._odometry[0][3]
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
        s, P = self._estimates[0]
        nu = (z0 - s[0], z1 - s[1], wrap_angle(z2 - s[2]))
        R = self._r_diag
        # S = H P H^T + R (3 x 3, symmetric) and its inverse by cofactors
        S = [[P[0] + R[0], P[1], P[2]], [P[4], P[5] + R[1], P[6]], [P[8], P[9], P[10] + R[2]]]
        Si = _inverse3(S)
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = Si
        nu0, nu1, nu2 = nu
        nis = (nu0 * a00 * nu0 + nu0 * a01 * nu1 + nu0 * a02 * nu2
               + nu1 * a10 * nu0 + nu1 * a11 * nu1 + nu1 * a12 * nu2
               + nu2 * a20 * nu0 + nu2 * a21 * nu1 + nu2 * a22 * nu2)
        self.nis.append(nis)
        if nis > c.gate:
            self.fixes_rejected += 1
            self._failed_in_row += 1
            if not (c.relock_after and self._failed_in_row > c.relock_after):
                return
            # Lost: the estimate of the fix's time restarts from the fix, as the run's start
            # does from its first fix (the bias estimate and its variance are kept).
            self.relocks += 1
            self._failed_in_row = 0
            s = (z0, z1, s[2] + nu[2], s[3])  # heading unwrapped
            P = (R[0], 0.0, 0.0, 0.0, 0.0, R[1], 0.0, 0.0, 0.0, 0.0, R[2], 0.0,
                 0.0, 0.0, 0.0, P[15])
        else:
            self._failed_in_row = 0
            self.fixes_used += 1
            s, P = self._updated(s, P, nu, Si)
        estimates = [(s, P)]
        predict = self._predict
        for d, g, extra, _ in islice(self._odometry, 1, None):
            s, P = predict(s, P, d, g, extra)
            estimates.append((s, P))
        self._estimates = deque(estimates, maxlen=self._lag + 1)
        self._s, self._P = s, P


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


def make_estimator(mode: str, vehicle: Any, model: Any, dt: float,
                   sensors: SensorModel | Mapping[str, float] | None = None,
                   seed: int = 0) -> Estimator | None:
    """The estimator of ``mode`` for ``vehicle`` (``None`` for ``ideal``); ``sensors``
    overrides :class:`SensorModel` fields by name."""
    if mode not in SENSING:
        raise ValueError(f"unknown sensing {mode!r}; valid: {', '.join(SENSING)}")
    if mode == "ideal":
        return None
    if sensors is None:
        sensors = SensorModel()
    elif not isinstance(sensors, SensorModel):
        valid = [f.name for f in fields(SensorModel)]
        unknown = sorted(set(sensors) - set(valid))
        if unknown:
            raise ValueError(f"unknown sensor parameter(s) {', '.join(unknown)}; valid: "
                             f"{', '.join(valid)}")
        sensors = SensorModel(**dict(sensors))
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
    estimate (16 floats each, row-major, as :attr:`Estimator.covariance`)."""
    return np.asarray(covariances, dtype=float).reshape(-1, 4, 4)[:, :3, :3].copy()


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
