"""The per-tick arithmetic of :class:`envs.sensing.Estimator`, compiled.

One control tick of the estimator is some two hundred floating-point operations (two
quantised encoders, the gyro, the EKF prediction of the state and its 6 x 6 covariance), and
in Python their interpretation costs more than the physics step they follow. Here they are
compiled with numba, on arrays that hold the filter's state, its constants and the history
the late fixes need, with the same operations in the same order as the module docstring of
:mod:`envs.sensing` writes them: no fused multiply-add and no reassociation (numba's default,
``fastmath`` off), so the estimates are those of the plain-float arithmetic bit for bit.

What runs once per fix (the Kalman update, the chi-square gate, the draws of the fix noise)
stays in Python with numpy (:meth:`envs.sensing.Estimator._fix`); what runs every tick and
after every fix is here:

* :func:`tick`: the wheel encoders, the gyro's delta-angle, the check of the two wheels
  against the gyro, the prediction, and the tick's row of the history;
* :func:`repredict`: the ticks since a late fix predicted again from their stored odometry.

Layouts (float64 arrays):

* the filter's state ``st`` (:data:`STATE_SIZE`): the estimate ``s`` (6) at :data:`S`, its
  covariance ``P`` (36, row-major) at :data:`P`, the last encoder readings (2) at
  :data:`WHEELS` and the true yaw of the last tick at :data:`YAW`;
* the constants ``c`` (:data:`CONSTANTS`, in that order);
* the history ``hist`` (``lag + 1`` rows of :data:`ROW_SIZE`), row ``k mod (lag + 1)`` for
  tick ``k``: the estimate after the tick (6), its covariance (36), the tick's odometry ``d,
  g, extra`` and the true pose ``x, y, yaw`` the fix of that tick measures.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["S", "P", "WHEELS", "YAW", "STATE_SIZE", "CONSTANTS", "ROW_SIZE", "ODOMETRY",
           "POSE", "constants", "tick", "repredict"]

S, P, WHEELS, YAW = 0, 6, 42, 44
STATE_SIZE = 45
ODOMETRY, POSE = 42, 45
ROW_SIZE = 48

CONSTANTS = ("dt", "wheel_step", "radius0", "radius1", "bias_tick", "arw_tick", "half_track",
             "consistency", "check_wheels", "odometry_scale", "quantisation", "sg2",
             "walk_b", "walk_k", "walk_beta")
"""The estimator's per-tick constants, in the order of the array ``c``."""


def constants(**values: float) -> np.ndarray:
    """The array ``c`` of :data:`CONSTANTS` from their values by name."""
    missing = sorted(set(CONSTANTS) - set(values))
    if missing:
        raise ValueError(f"missing estimator constant(s) {', '.join(missing)}")
    return np.array([float(values[name]) for name in CONSTANTS])


@njit(cache=True)
def _predict(src: np.ndarray, dst: np.ndarray, d: float, g: float, extra: float,
             c: np.ndarray) -> None:  # pragma: no cover - compiled
    """One EKF prediction from ``src[0:42]`` (``s``, ``P``) into ``dst[0:42]``: ``F P F^T +
    Q`` with ``F = I + E``, whose nonzero entries of ``E`` are in rows 0 and 1 (columns 2-5)
    and ``E23 = -dt``; ``Q = G diag(sd^2, sg^2) G^T`` plus the random walks (the EKF of
    :mod:`envs.sensing`). ``src`` and ``dst`` may be the same array."""
    dt = c[0]
    x, y, th, b, k, beta = src[0], src[1], src[2], src[3], src[4], src[5]
    turn = g - b * dt
    m = th + 0.5 * turn
    cm, sm = math.cos(m), math.sin(m)
    a, ad = (1.0 + k) * d, abs(d)
    cc = beta * ad
    dx, dy = a * cm - cc * sm, a * sm + cc * cm
    e02, e03, e04, e05 = -dy, 0.5 * dt * dy, d * cm, -ad * sm
    e12, e13, e14, e15 = dx, -0.5 * dt * dx, d * sm, ad * cm
    e23 = -dt
    # P is symmetric: its upper triangle
    p00, p01, p02, p03, p04, p05 = src[6], src[7], src[8], src[9], src[10], src[11]
    p11, p12, p13, p14, p15 = src[13], src[14], src[15], src[16], src[17]
    p22, p23, p24, p25 = src[20], src[21], src[22], src[23]
    p33, p34, p35 = src[27], src[28], src[29]
    p44, p45, p55 = src[34], src[35], src[41]
    # U = F P, rows 0-2 (the entries M needs)
    u00 = p00 + e02 * p02 + e03 * p03 + e04 * p04 + e05 * p05
    u01 = p01 + e02 * p12 + e03 * p13 + e04 * p14 + e05 * p15
    u02 = p02 + e02 * p22 + e03 * p23 + e04 * p24 + e05 * p25
    u03 = p03 + e02 * p23 + e03 * p33 + e04 * p34 + e05 * p35
    u04 = p04 + e02 * p24 + e03 * p34 + e04 * p44 + e05 * p45
    u05 = p05 + e02 * p25 + e03 * p35 + e04 * p45 + e05 * p55
    u11 = p11 + e12 * p12 + e13 * p13 + e14 * p14 + e15 * p15
    u12 = p12 + e12 * p22 + e13 * p23 + e14 * p24 + e15 * p25
    u13 = p13 + e12 * p23 + e13 * p33 + e14 * p34 + e15 * p35
    u14 = p14 + e12 * p24 + e13 * p34 + e14 * p44 + e15 * p45
    u15 = p15 + e12 * p25 + e13 * p35 + e14 * p45 + e15 * p55
    u22, u23 = p22 + e23 * p23, p23 + e23 * p33
    u24, u25 = p24 + e23 * p34, p25 + e23 * p35
    # M = U F^T: the pose block (its other entries are U's and P's)
    m00 = u00 + e02 * u02 + e03 * u03 + e04 * u04 + e05 * u05
    m01 = u01 + e12 * u02 + e13 * u03 + e14 * u04 + e15 * u05
    m11 = u11 + e12 * u12 + e13 * u13 + e14 * u14 + e15 * u15
    m02, m12, m22 = u02 + e23 * u03, u12 + e23 * u13, u22 + e23 * u23
    # + Q
    sd = c[9] * ad + c[10] + extra
    sd2, sg2 = sd * sd, c[11]
    g00, g10 = (1.0 + k) * cm, (1.0 + k) * sm
    g01, g11 = -0.5 * dy, 0.5 * dx
    m00 += sd2 * g00 * g00 + sg2 * g01 * g01
    m01 += sd2 * g00 * g10 + sg2 * g01 * g11
    m11 += sd2 * g10 * g10 + sg2 * g11 * g11
    m02 += sg2 * g01
    m12 += sg2 * g11
    m22 += sg2
    p33, p44, p55 = p33 + c[12], p44 + c[13], p55 + c[14]
    dst[0], dst[1], dst[2], dst[3], dst[4], dst[5] = x + dx, y + dy, th + turn, b, k, beta
    dst[6], dst[7], dst[8], dst[9], dst[10], dst[11] = m00, m01, m02, u03, u04, u05
    dst[12], dst[13], dst[14], dst[15], dst[16], dst[17] = m01, m11, m12, u13, u14, u15
    dst[18], dst[19], dst[20], dst[21], dst[22], dst[23] = m02, m12, m22, u23, u24, u25
    dst[24], dst[25], dst[26], dst[27], dst[28], dst[29] = u03, u13, u23, p33, p34, p35
    dst[30], dst[31], dst[32], dst[33], dst[34], dst[35] = u04, u14, u24, p34, p44, p45
    dst[36], dst[37], dst[38], dst[39], dst[40], dst[41] = u05, u15, u25, p35, p45, p55


@njit(cache=True)
def tick(st: np.ndarray, c: np.ndarray, hist: np.ndarray, row: int, q0: float, q1: float,
         yaw: float, noise: float, x: float, y: float) -> None:  # pragma: no cover - compiled
    """One control tick of :meth:`envs.sensing.Estimator.update` on the filter's state
    ``st``: the encoders ``q0, q1`` quantised, the gyro's delta-angle (the true change of
    ``yaw`` plus the bias and ``noise`` times the angle random walk of a tick), the travel
    ``d`` of the reference point with the check of the wheels against the gyro, and the
    prediction. With ``row >= 0`` the tick is kept in ``hist[row]`` (with the true pose
    ``x, y, yaw``) for the late fixes."""
    step = c[1]
    e0, e1 = step * math.floor(q0 / step), step * math.floor(q1 / step)
    d0, d1 = c[2] * (e0 - st[42]), c[3] * (e1 - st[43])
    st[42], st[43] = e0, e1
    g = (yaw - st[44]) + c[4] + c[5] * noise
    st[44] = yaw
    extra = 0.0
    if c[8] != 0.0:
        half = c[6]
        c0 = d0 + half * g
        c1 = d1 - half * g
        gap = abs(c0 - c1)
        if gap <= c[7]:
            d = 0.5 * (d0 + d1)
        else:
            d = c0 if abs(c0) < abs(c1) else c1
            extra = 0.5 * gap
    else:
        d = 0.5 * (d0 + d1)
    _predict(st, st, d, g, extra, c)
    if row >= 0:
        h = hist[row]
        for i in range(42):
            h[i] = st[i]
        h[42], h[43], h[44], h[45], h[46], h[47] = d, g, extra, x, y, yaw


@njit(cache=True)
def repredict(st: np.ndarray, c: np.ndarray, hist: np.ndarray,
              oldest: int) -> None:  # pragma: no cover - compiled
    """The rows after ``hist[oldest]`` (whose estimate a fix has just updated) predicted
    again from their stored odometry, in the order of their ticks; the last is the filter's
    state ``st`` now."""
    n = hist.shape[0]
    src = oldest
    for j in range(1, n):
        dst = (oldest + j) % n
        h = hist[dst]
        _predict(hist[src], h, h[42], h[43], h[44], c)
        src = dst
    last = hist[src]
    for i in range(42):
        st[i] = last[i]
