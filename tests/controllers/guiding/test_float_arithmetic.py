"""The plain-float per-call arithmetic of the step machinery gives numpy's bits.

The sampled loop's controllers compute with Python floats where they used numpy on 2-6
elements; these tests compare the two byte for byte on random states and inputs (zeros and
negative zeros included), so a change of the order of operations fails here.
"""

import math

import numpy as np
import pytest

from controllers.guiding.primitives import InputBounds
from controllers.interception.tip import InputPlan
from envs import systems


def _inputs(rng, m, k):
    u = rng.normal(size=m) * 0.3
    if k % 3 == 0:
        u[rng.integers(m)] = 0.0
    if k % 5 == 0:
        u[rng.integers(m)] = -0.0
    return u


def _state(rng: np.random.Generator, n: int, k: int, nan: bool = False) -> np.ndarray:
    """A random state of the k-th case, with an entry at zero (every 4th), at negative zero
    (every 7th) and, if ``nan``, a NaN (every 23rd)."""
    x = rng.normal(size=n) * 0.5
    if k % 4 == 0:
        x[rng.integers(n)] = 0.0
    if k % 7 == 0:
        x[rng.integers(n)] = -0.0
    if nan and k % 23 == 0:
        x[rng.integers(n)] = math.nan
    return x


@pytest.mark.parametrize("name", systems.names())
def test_euler_step_has_the_bits_of_numpys_product(name):
    """Every system (the vehicles through their generated step, the others row by row or
    through numpy's product), at the approach factor's and the filter's step lengths."""
    system = systems.get(name)
    rng = np.random.default_rng(2000)
    for k in range(300):
        x = _state(rng, system.n, k)
        u = _inputs(rng, system.m, k)
        for dt in (1e-4, 0.005):
            expected = x + dt * (system.G(x) @ u)
            got = np.array(system.euler_step(x.tolist(), u.tolist(), dt))
            assert got.tobytes() == expected.tobytes()


@pytest.mark.parametrize("name", systems.names())
def test_held_euler_step_has_the_bits_of_euler_step(name):
    """The step along a held input (only the rows of its nonzero inputs evaluated) is
    ``euler_step`` byte for byte: zero and negative-zero inputs and states, NaN states."""
    system = systems.get(name)
    rng = np.random.default_rng(2008)
    for k in range(200):
        x = _state(rng, system.n, k, nan=True)
        u = _inputs(rng, system.m, k)
        if k % 2 == 0:
            u[rng.integers(system.m)] = 0.0
        step = system.held_euler_step(u.tolist())
        for dt in (1e-4, 0.005):
            expected = np.array(system.euler_step(x.tolist(), u.tolist(), dt))
            assert np.array(step(x.tolist(), dt)).tobytes() == expected.tobytes()


def test_a_held_step_leaves_a_row_only_where_its_entry_is_finite():
    """Rows of zero inputs are left as they are for the vehicles (entries of sin, cos, tan,
    sec: finite at every finite state), not where an entry can be infinite."""
    for name in ("unicycle", "fwd_car", "trailer_robot", "fire_truck"):
        assert systems.get(name)._entries_finite()
    assert not systems.get("hopping_robot")._entries_finite()


def test_the_vehicles_have_a_generated_euler_step():
    """The sampled loop's vehicles take the one-call step (one nonzero entry per row of G)."""
    for name in ("unicycle", "fwd_car", "trailer_robot", "fire_truck"):
        assert callable(systems.get(name)._euler_function())
    assert systems.get("brockett")._euler_function() is False  # x3' = x2 u1 - x1 u2


def test_input_bounds_factor_matches_numpy_and_keeps_nan():
    bounds = InputBounds.of((0.2, 0.3, 1.5), 3)
    limits = np.asarray(bounds.limits)
    rng = np.random.default_rng(2001)
    for k in range(300):
        u = _inputs(rng, 3, k) * 5.0
        ratio = np.max(np.abs(u) / limits)
        expected = 1.0 if ratio <= 1.0 else float(1.0 / ratio)
        assert bounds.factor(u) == expected
        assert bounds.factor(u.tolist()) == expected
    assert math.isnan(bounds.factor([0.1, math.nan, 9.0]))
    assert bounds.factor([0.1, 0.1, 0.1]) == 1.0
    assert bounds.factor([0.1, math.inf, 0.0]) == 0.0  # 1 / inf, as numpy's
    one = InputBounds.of(0.5, 1)
    assert one.factor([-2.0]) == 0.25 and one.factor([0.25]) == 1.0


def test_input_bounds_survive_a_pickle():
    """The bounds' generated factor is rebuilt from the limits (a process pool pickles them)."""
    import pickle

    bounds = InputBounds.of((0.2, 0.3), 2)
    again = pickle.loads(pickle.dumps(bounds))
    assert again == bounds and again.factor([0.4, 0.3]) == bounds.factor([0.4, 0.3]) == 0.5


def test_one_harmonic_plan_matches_the_general_expression():
    rng = np.random.default_rng(2002)
    for k in range(200):
        plan = InputPlan(1.3, rng.normal(size=2), rng.normal(size=(2, 1)),
                         rng.normal(size=(2, 1)))
        if k % 4 == 0:
            plan.sin_amp[1, 0] = 0.0
        tau = float(rng.uniform(0.0, 1.3))
        n = np.arange(1, 2)
        ph = (2.0 * math.pi / plan.T) * tau * n
        expected = plan.dc + plan.sin_amp @ np.sin(ph) + plan.cos_amp @ np.cos(ph)
        assert plan(tau).tobytes() == expected.tobytes()


@pytest.mark.parametrize("name", ["trailer_robot", "fire_truck", "underwater_m2"])
def test_all_guiding_values_in_one_call_match_each_alone(name):
    """The combined strategies' ``V_all`` gives every ``V_i`` with the bits of its own
    compiled function (floats, as the single functions return)."""
    from controllers.guiding.combined import _DATA
    from controllers.guiding.m_function_numerics import compile_numerics

    system = systems.get(name)
    comp = compile_numerics(system, _DATA[name](system), None)
    rng = np.random.default_rng(2004)
    for k in range(200):
        x = (rng.normal(size=system.n) * 0.4).tolist()
        if k % 5 == 0:
            x[k % system.n] = -0.0
        values = comp.V_all(x)
        assert all(type(v) is float for v in values)
        expected = [V(np.array(x)) for V in comp.V]
        assert np.array(values).tobytes() == np.array(expected).tobytes()


def test_a_sinusoid_period_gives_its_input_as_floats():
    """``SinusoidLaw.values`` is ``u(t)`` of thesis (3.104) as floats, the array ``u(t)``
    holds the same numbers."""
    from controllers.guiding.motions import Sinusoid

    motion = Sinusoid(m=3, a_input=2, b_input=0, k=2, a=0.6, b=-1.5, T=0.8)
    law = motion.law(1.25)
    w = 2.0 * math.pi / 0.8
    for t in np.linspace(1.25, 2.05, 17).tolist():
        s = t - 1.25
        values = law.values(t)
        assert values == [-1.5 * math.cos(2 * w * s), 0.0, 0.6 * math.sin(w * s)]
        assert law(t).tobytes() == np.array(values).tobytes()


def _vectors(rng, n, k):
    a = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n)
    b = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n)
    if k % 2 == 0:
        b = -a * (1.0 + 1e-12 * rng.normal(size=n))  # cancellation: the order of the sum shows
    if k % 3 == 0:
        a[rng.integers(n)] = 0.0
    if k % 5 == 0:
        a[rng.integers(n)] = -0.0
        b[rng.integers(n)] = -0.0
    return a, b


@pytest.mark.parametrize("n", range(1, 9))
def test_dot_has_the_bits_of_numpys_dot(n):
    """``lie.dot`` and ``lie.dot_function(n)`` give ``float(np.dot(a, b))`` byte for byte
    (zeros with their signs included), from lists and from arrays."""
    from controllers import lie

    dot_n = lie.dot_function(n)
    rng = np.random.default_rng(2005)
    for k in range(400):
        a, b = _vectors(rng, n, k)
        expected = np.array(float(np.dot(a, b)))
        for got in (dot_n(a.tolist(), b.tolist()), lie.dot(a.tolist(), b.tolist()),
                    lie.dot(a, b)):
            assert type(got) is float
            assert np.array(got).tobytes() == expected.tobytes()
    with pytest.raises(ValueError, match="lengths"):
        lie.dot([1.0] * n, [1.0] * (n + 1))


@pytest.mark.parametrize("name", ["unicycle", "fwd_car_extension"])
def test_projection_matches_the_dot_with_the_lambdified_field(name):
    """``x^T f(x)`` of ``lie.lambdify_projection`` is ``np.dot(x, lambdify_field(f)(x))`` for the
    rectified form's last field and brackets (the guards of the thesis §2.3 strategy)."""
    from controllers import lie
    from controllers.guiding.car import extension_system
    from controllers.guiding.rectified_form import RectifiedForm

    system = extension_system() if name == "fwd_car_extension" else systems.get(name)
    sym = system.symbols
    last = system.fields[-1]
    fields = [last] + [lie.bracket(g, last, sym) for g in system.fields[:-1]]
    form = RectifiedForm.of(system)
    rng = np.random.default_rng(2006)
    for f in fields:
        projection = lie.lambdify_projection(f, sym)
        field_at = lie.lambdify_field(f, sym)
        for k in range(300):
            x = rng.normal(size=system.n) * 2.0
            if k % 4 == 0:
                x[rng.integers(system.n)] = -0.0
            expected = np.array(float(np.dot(x, field_at(x))))
            for got in (projection(x.tolist()), projection(x)):
                assert np.array(got).tobytes() == expected.tobytes()
    x = rng.normal(size=system.n)
    assert form.last_rate(x) == float(np.dot(x, form.last_field(x)))
    assert [r(x) for r in form.bracket_rates] == [float(np.dot(x, b(x))) for b in form.brackets]


@pytest.mark.parametrize("name", ["unicycle", "fwd_car", "trailer_robot", "brockett"])
def test_euler_steps_are_euler_step_repeated(name):
    """The held-input steps of the filter's prediction are the single steps repeated, with a
    zero component met along the way and a non-finite input (the slow paths) included."""
    system = systems.get(name)
    rng = np.random.default_rng(2007)
    for k in range(100):
        x = (rng.normal(size=system.n) * 0.5).tolist()
        if k % 5 == 0:
            x[rng.integers(system.n)] = 0.0
        u = _inputs(rng, system.m, k).tolist()
        steps = 1 + k % 3
        if k % 17 == 0:
            u[0], steps = math.inf, 1  # (a second step would meet cos(inf))
        expected = x
        for _ in range(steps):
            expected = system.euler_step(expected, u, 0.005)
        got = system.euler_steps(x, u, 0.005, steps)
        assert np.array(got).tobytes() == np.array(expected).tobytes()
    assert system.euler_steps([0.1] * system.n, [0.0] * system.m, 0.005, 0) == [0.1] * system.n
