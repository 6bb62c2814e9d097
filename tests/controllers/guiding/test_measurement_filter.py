"""The model-predicted measurement filter (controllers.guiding.measurement_filter).

Checked against closed forms: white noise of variance sigma^2 leaves sigma^2 k / (2 - k) in the
estimate of a first-order recursion; along a known motion the prediction removes the lag
``v tau`` that a plain low-pass filter has; angle innovations are wrapped.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.guiding.measurement_filter import ModelFilter, filter_gain, noise_ratio
from controllers.guiding.motions import Sinusoid
from envs import systems
from envs.angles import wrap_angle
from envs.control import Command

H = 0.01  # the sampled loop's control tick [s]


def _run(filt, truth, u, sigma, steps, seed=7):
    """Feed ``steps`` noisy samples of the unicycle (theta, x, y) driven by constant ``u``;
    returns the estimation errors."""
    uni = filt.system
    rng = np.random.default_rng(seed)
    x = np.array(truth, dtype=float)
    filt.reset(x + sigma * rng.standard_normal(3), 0.0)
    errors = []
    for k in range(1, steps + 1):
        x = x + H * (uni.G(x) @ u)  # heading constant: Euler is exact
        est = filt.update(k * H, x + sigma * rng.standard_normal(3))
        filt.commanded(Command(u=np.asarray(u, float)))
        errors.append(est - x)
    return np.array(errors)


def test_white_noise_is_reduced_by_the_first_order_ratio():
    """At rest, 20000 samples of sigma = 2.5 mm: the estimate's standard deviation is
    sigma * sqrt(k / (2 - k)) (0.158 sigma at tau = 0.2 s, 10 ms), within 5 %."""
    filt = ModelFilter(systems.get("unicycle"), tau=0.2)
    sigma = 0.0025
    errors = _run(filt, [0.0, 0.0, 0.0], np.zeros(2), sigma, 20000)[500:]
    expected = sigma * noise_ratio(H, 0.2)
    assert noise_ratio(H, 0.2) == pytest.approx(math.sqrt(0.0488 / 1.9512), rel=2e-3)
    np.testing.assert_allclose(errors.std(axis=0), expected, rtol=0.05)


def test_the_prediction_removes_the_lag_of_a_low_pass_filter():
    """Driving at 0.5 m/s along the heading 0.3 rad: the estimate's mean error stays below
    1 mm, where a low-pass filter of the same tau lags by v tau = 10 cm."""
    filt = ModelFilter(systems.get("unicycle"), tau=0.2)
    errors = _run(filt, [0.3, 0.0, 0.0], np.array([0.0, 0.5]), 0.0025, 3000)[200:]
    assert np.all(np.abs(errors.mean(axis=0)) < 1e-3)
    # without the prediction (no command known) the same filter is a low-pass: it lags
    lagging = ModelFilter(systems.get("unicycle"), tau=0.2)
    rng = np.random.default_rng(3)
    uni, x = lagging.system, np.array([0.3, 0.0, 0.0])
    lagging.reset(x, 0.0)
    for k in range(1, 3001):
        x = x + H * (uni.G(x) @ np.array([0.0, 0.5]))
        est = lagging.update(k * H, x + 0.0025 * rng.standard_normal(3))
    assert np.hypot(*(x - est)[1:]) == pytest.approx(0.5 * 0.2, rel=0.05)


def test_angle_innovations_are_wrapped():
    """A heading estimate at pi - 0.01 and a measurement at -pi + 0.01 (0.02 rad apart across
    the cut) move the estimate by k * 0.02 across pi, not by k * (2 pi - 0.02) towards 0."""
    filt = ModelFilter(systems.get("unicycle"), tau=0.2)
    filt.reset(np.array([math.pi - 0.01, 0.0, 0.0]), 0.0)
    est = filt.update(H, np.array([-math.pi + 0.01, 0.0, 0.0]))
    assert est[0] == pytest.approx(math.pi - 0.01 + filter_gain(H, 0.2) * 0.02, abs=1e-12)


def test_bad_time_constant_is_refused():
    with pytest.raises(ValueError, match="tau must be positive"):
        ModelFilter(systems.get("unicycle"), tau=0.0)


def test_the_strategy_decides_on_the_estimate():
    """The fire truck's combined strategy with ``filter_tau``: a 1 cm jump of the measured y
    in one tick moves the y the strategy sees (its V_B diagnostic) by k * 1 cm only
    (k = filter_gain(0.01, 0.2) = 0.049), up to the tick's own motion; without the filter by
    the whole centimetre."""
    from controllers.guiding.combined import make_strategy

    truck = systems.get("fire_truck")
    x0 = np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.0])
    jump = x0 + np.array([0.0, 0.0, 0.0, 0.01, 0.0, 0.0])
    seen = {}
    for tau in (None, 0.2):
        strategy = make_strategy(truck, tol=5e-3, eps=5e-5, bounds=0.5, filter_tau=tau)
        strategy.reset(x0, 0.0)
        strategy(0.0, x0)
        d = strategy(H, jump).diagnostics
        # V_B = (x^2 + y^2 + x6^2) / 2; the first tick drives x by at most 5 mm at heading 0
        # (y, x6 unchanged), which adds at most (5 mm)^2 / (2 * 0.5 m) = 2.5e-5 to sqrt(2 V_B)
        seen[tau] = math.sqrt(2.0 * d["V_B"]) - 0.5
    assert seen[None] == pytest.approx(0.01, abs=1e-4)
    assert seen[0.2] == pytest.approx(filter_gain(H, 0.2) * 0.01, abs=1e-4)


def _array_filter(system, tau, ticks):
    """The filter of the module docstring in numpy arrays: ``(t, y, command)`` per tick
    (the command given after the tick's estimate), the estimates."""
    angles = np.flatnonzero(system.angle_mask)
    x, t_last, command, out = None, 0.0, None, []
    for t, y, next_command in ticks:
        if x is None:
            x = np.array(y, dtype=float)
        else:
            pred = x.copy()
            if command is not None and t > t_last:
                steps = max(1, math.ceil((t - t_last) / 0.005))
                h = (t - t_last) / steps
                for j in range(steps):
                    u = command.input(t_last + (j + 0.5) * h, pred)
                    pred = pred + h * (system.G(pred) @ u)
            innovation = y - pred
            for i in angles:
                innovation[i] = wrap_angle(float(innovation[i]))
            x = pred + filter_gain(t - t_last, tau) * innovation
        t_last, command = t, next_command
        out.append(x.copy())
    return out


@pytest.mark.parametrize("name", ["trailer_robot", "fire_truck", "unicycle"])
def test_the_float_filter_has_the_bits_of_the_array_arithmetic(name):
    """Noisy samples at irregular intervals (a few exactly zero components, angles across the
    cut now and then), commands that alternate between constant inputs (signed zeros among
    them) and sinusoid periods: the estimates of :class:`ModelFilter` are those of the array
    formulation, bit for bit."""
    system = systems.get(name)
    rng = np.random.default_rng(2003)
    sinusoid = Sinusoid(m=system.m, a_input=0, b_input=1, k=2, a=0.7, b=-0.4, T=0.9)
    ticks, t = [], 0.0
    for k in range(400):
        t += H * (1.0 + 1e-13 * rng.integers(-3, 4)) if k % 50 else 0.013
        y = 0.3 * rng.standard_normal(system.n)
        if k % 9 == 0:
            y[rng.integers(system.n)] = 0.0
        if k % 11 == 0:  # angles measured across the cut
            y[system.angle_mask] += 6.0
        if k % 3 == 0:
            cmd = sinusoid.command(t - 0.1 * rng.random(), t)
        else:
            u = rng.standard_normal(system.m)
            u[rng.integers(system.m)] = -0.0 if k % 2 else 0.0
            cmd = Command(u=u)
        ticks.append((t, y, cmd))
    filt = ModelFilter(system, tau=0.2)
    got = []
    for t, y, cmd in ticks:
        got.append(filt.update(t, y))
        filt.commanded(cmd)
    for a, b in zip(got, _array_filter(system, 0.2, ticks)):
        assert a.tobytes() == b.tobytes()


def test_a_shared_read_only_input_predicts_as_a_fresh_one():
    """A step's commands share one read-only input (its prediction is prepared once for it):
    the estimates are those of a fresh array per command, bit for bit; a writable input that
    is changed in place between calls is read anew."""
    uni = systems.get("unicycle")
    rng = np.random.default_rng(2009)
    shared = np.array([0.2, 0.3])
    shared.flags.writeable = False
    filters = [ModelFilter(uni, 0.2) for _ in range(3)]
    x0 = np.array([0.3, -0.5, 0.2])
    for f in filters:
        f.reset(x0, 0.0)
    mutable = np.array([0.2, 0.3])
    for k in range(1, 60):
        y = x0 + 0.01 * rng.standard_normal(3)
        estimates = [f.estimate(k * H, y) for f in filters]
        assert np.array(estimates[0]).tobytes() == np.array(estimates[1]).tobytes()
        assert np.array(estimates[2]).tobytes() == np.array(estimates[1]).tobytes()
        value = [0.2, 0.3] if k < 30 else [-0.1, 0.25]
        filters[0].commanded(Command(u=shared if k < 30 else np.array(value)))
        filters[1].commanded(Command(u=np.array(value)))
        mutable[:] = value
        filters[2].commanded(Command(u=mutable))
