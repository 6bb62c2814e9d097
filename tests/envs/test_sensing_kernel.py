"""The compiled tick of the estimator (envs.sensing_kernel) is the EKF of envs.sensing: its
prediction is ``F P F^T + Q`` with the Jacobians of the motion model, its history re-predicts
exactly what it stored, and the estimator built on it keeps every estimate of the recorded
runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import sensing_kernel as kernel

DT = 0.01
CONSTANTS = dict(dt=DT, wheel_step=2 * math.pi / 4096, radius0=0.15, radius1=0.15,
                 bias_tick=2e-3 * DT, arw_tick=2.5e-4 * math.sqrt(DT), half_track=0.2,
                 consistency=5 * (2 * math.pi / 4096) * 0.15, check_wheels=1.0,
                 odometry_scale=0.01, quantisation=(2 * math.pi / 4096) * 0.15 / math.sqrt(6),
                 sg2=(2.5e-4) ** 2 * DT, walk_b=1e-10 * DT, walk_k=2.5e-5 * DT,
                 walk_beta=1e-6 * DT)


def _ekf_prediction(s: np.ndarray, P: np.ndarray, d: float, g: float, extra: float,
                    c: dict) -> tuple[np.ndarray, np.ndarray]:
    """The prediction of the envs.sensing docstring with numpy matrices: the motion model,
    its Jacobians F (state) and G (travel, gyro), Q = G diag(sd^2, sg^2) G^T + walks."""
    x, y, th, b, k, beta = s
    turn = g - b * c["dt"]
    m = th + 0.5 * turn
    a, ad = (1 + k) * d, abs(d)
    dx = a * math.cos(m) - beta * ad * math.sin(m)
    dy = a * math.sin(m) + beta * ad * math.cos(m)
    F = np.eye(6)
    # d(x+, y+)/d(theta, b, k, beta); theta and b enter through m = theta + (g - b dt) / 2
    F[0, 2], F[1, 2] = -dy, dx
    F[0, 3], F[1, 3] = 0.5 * c["dt"] * dy, -0.5 * c["dt"] * dx
    F[0, 4], F[1, 4] = d * math.cos(m), d * math.sin(m)
    F[0, 5], F[1, 5] = -ad * math.sin(m), ad * math.cos(m)
    F[2, 3] = -c["dt"]
    G = np.zeros((6, 2))
    G[0, 0], G[1, 0] = (1 + k) * math.cos(m), (1 + k) * math.sin(m)
    G[0, 1], G[1, 1], G[2, 1] = -0.5 * dy, 0.5 * dx, 1.0
    sd = c["odometry_scale"] * ad + c["quantisation"] + extra
    Q = G @ np.diag([sd * sd, c["sg2"]]) @ G.T
    Q[3, 3] += c["walk_b"]
    Q[4, 4] += c["walk_k"]
    Q[5, 5] += c["walk_beta"]
    return np.array([x + dx, y + dy, th + turn, b, k, beta]), F @ P @ F.T + Q


def _state(rng: np.random.Generator) -> np.ndarray:
    st = np.zeros(kernel.STATE_SIZE)
    st[kernel.S:kernel.P] = rng.normal(0.0, [1.0, 1.0, 2.0, 1e-3, 0.03, 0.01])
    A = rng.normal(size=(6, 6)) * 0.05
    st[kernel.P:kernel.WHEELS] = (A @ A.T + 1e-6 * np.eye(6)).ravel()
    st[kernel.WHEELS:kernel.YAW] = rng.uniform(-50, 50, 2)
    st[kernel.YAW] = st[2]
    return st


@pytest.mark.parametrize("seed", range(5))
def test_a_tick_is_the_ekf_prediction_of_the_encoders_and_the_gyro(seed):
    """Both wheels rolling the same arc (they agree with the gyro): the travel is their mean,
    the gyro's delta-angle the true turn plus the bias and the noise, and the estimate and
    covariance move as the numpy EKF moves them."""
    rng = np.random.default_rng(seed)
    c = kernel.constants(**CONSTANTS)
    st = _state(rng)
    before = st.copy()
    turn, noise = 0.01 * rng.normal(), rng.normal()
    arc = 0.004 * rng.normal()  # metres of the axle's centre
    half = CONSTANTS["half_track"]
    q0 = before[kernel.WHEELS] + (arc - half * turn) / CONSTANTS["radius0"]
    q1 = before[kernel.WHEELS + 1] + (arc + half * turn) / CONSTANTS["radius1"]
    hist = np.zeros((3, kernel.ROW_SIZE))
    kernel.tick(st, c, hist, 1, q0, q1, before[kernel.YAW] + turn, noise, 0.5, -0.25)
    step = CONSTANTS["wheel_step"]
    e0, e1 = step * math.floor(q0 / step), step * math.floor(q1 / step)
    d = 0.5 * (CONSTANTS["radius0"] * (e0 - before[kernel.WHEELS])
               + CONSTANTS["radius1"] * (e1 - before[kernel.WHEELS + 1]))
    g = turn + CONSTANTS["bias_tick"] + CONSTANTS["arw_tick"] * noise
    s, P = _ekf_prediction(before[:6], before[6:42].reshape(6, 6), d, g, 0.0, CONSTANTS)
    np.testing.assert_allclose(st[:6], s, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(st[6:42].reshape(6, 6), P, rtol=1e-12, atol=1e-16)
    assert st[kernel.WHEELS:kernel.YAW].tolist() == [e0, e1]
    # the tick's row of the history: the estimate after it, its odometry, the true pose
    assert hist[1, :42].tolist() == st[:42].tolist()
    assert hist[1, kernel.ODOMETRY:kernel.POSE].tolist() == pytest.approx([d, g, 0.0], abs=1e-15)
    assert hist[1, kernel.POSE:].tolist() == [0.5, -0.25, before[kernel.YAW] + turn]
    assert not hist[0].any() and not hist[2].any()


def test_a_wheel_that_disagrees_with_the_gyro_is_not_travel():
    """One wheel turning a metre while the other and the gyro say the vehicle stood: the
    wheel that turned less is the travel, and half the disagreement is added to the travel's
    standard deviation."""
    rng = np.random.default_rng(7)
    c = kernel.constants(**{**CONSTANTS, "bias_tick": 0.0})
    st = _state(rng)
    st[kernel.WHEELS:kernel.YAW] = 0.0
    before = st.copy()
    kernel.tick(st, c, np.zeros((1, kernel.ROW_SIZE)), -1, 1.0 / CONSTANTS["radius0"], 0.0,
                before[kernel.YAW], 0.0, 0.0, 0.0)
    e0 = CONSTANTS["wheel_step"] * math.floor((1.0 / CONSTANTS["radius0"])
                                              / CONSTANTS["wheel_step"])
    gap = CONSTANTS["radius0"] * e0
    s, P = _ekf_prediction(before[:6], before[6:42].reshape(6, 6), 0.0, 0.0, 0.5 * gap,
                           CONSTANTS)
    np.testing.assert_allclose(st[:6], s, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(st[6:42].reshape(6, 6), P, rtol=1e-12, atol=1e-16)
    assert st[0] == before[0] and st[1] == before[1]  # no travel


def test_repredicting_the_history_gives_back_what_the_ticks_stored():
    """The history re-predicted from its oldest row, unchanged, is the rows the ticks wrote,
    bit for bit: what a late fix re-predicts is the filter's own prediction."""
    rng = np.random.default_rng(3)
    c = kernel.constants(**CONSTANTS)
    st = _state(rng)
    lag = 4
    hist = np.zeros((lag + 1, kernel.ROW_SIZE))
    hist[0, :42] = st[:42]
    q = st[kernel.WHEELS:kernel.YAW].copy()
    yaw = st[kernel.YAW]
    for k in range(1, 13):  # past one turn of the ring
        q += rng.normal(0.02, 0.01, 2)
        yaw += 0.002 * rng.normal()
        kernel.tick(st, c, hist, k % (lag + 1), q[0], q[1], yaw, rng.normal(), 0.1 * k, 0.0)
    stored, now = hist.copy(), st.copy()
    kernel.repredict(st, c, hist, (12 + 1) % (lag + 1))
    assert hist.tobytes() == stored.tobytes()
    assert st.tobytes() == now.tobytes()


def test_constants_are_named_and_complete():
    c = kernel.constants(**CONSTANTS)
    assert c.tolist() == [float(CONSTANTS[n]) for n in kernel.CONSTANTS]
    with pytest.raises(ValueError, match="missing estimator constant"):
        kernel.constants(dt=0.01)


def test_an_estimator_pickled_mid_run_goes_on_with_the_same_estimates():
    """A run's estimator copied to another process (pickle) holds the compiled kernels by
    reference and its state as arrays: both copies make the same next estimates."""
    import pickle

    from experiments.bench.sensing_fingerprint import still_estimator

    est, q = still_estimator("fused", gyro_arw=1e-3)
    a, b = est.wheel_qadr
    for k in range(45):  # past two fixes
        q[a] += 0.01
        q[b] += 0.012
        est.update(q, 0.001 * k, 0.0, 0.0002 * k)
    copy = pickle.loads(pickle.dumps(est))
    for k in range(45, 90):
        q[a] += 0.01
        q[b] += 0.012
        for e in (est, copy):
            e.update(q, 0.001 * k, 0.0, 0.0002 * k)
    assert est.s.tobytes() == copy.s.tobytes() and est.P.tobytes() == copy.P.tobytes()
    assert est.fixes_used == copy.fixes_used > 2
