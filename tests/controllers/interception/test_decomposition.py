"""Decomposition examples of thesis §4.7 (decompositions with sinusoids of
docs/thesis/trajectory_interception.md; results in docs/interception_decomposition.md)."""

import math

import numpy as np
import pytest
import sympy as sp
from chatter import assert_no_chattering
from scipy.integrate import solve_ivp

import controllers
from controllers.interception import decomposition as D
from controllers.interception.decomposition_examples import EXAMPLES, Ordering, SinusoidPattern
from controllers.interception.extension import Extension
from controllers.interception.nilpotent import NilpotentModel, NotNilpotentError, word_field
from controllers.interception.tip import Oscillation
from envs import systems
from envs.control import ControllerFailure
from envs.kinematic import KinematicEnv
from envs.trajectory import CONTROLLER_FAILURE, CONVERGED

KEYS = list(EXAMPLES)
_BUILT = {}


def make(key, printed=False, **params):
    """A fresh controller of example ``key`` with registry defaults overridden by ``params``."""
    ex = EXAMPLES[key]
    kw = {**D._registry_defaults(ex, printed), **params}
    return D.build(systems.get(ex.system), ex, printed, **kw)


def cached(key):
    if key not in _BUILT:
        _BUILT[key] = make(key)
    return _BUILT[key]


def form(key):
    ex = EXAMPLES[key]
    return D.Chapter4Form.of(systems.get(ex.system), ex.ordering, ex.s1_size)


def same(a, b):
    return all(sp.simplify(x - y) == 0 for x, y in zip(a, b))


def rollout(ctrl, x0, t_final=120.0, rel_tol=1e-4):
    x0 = np.asarray(x0, float)
    return KinematicEnv(ctrl.system).rollout(ctrl, x0, t_final,
                                             tol=rel_tol * float(np.linalg.norm(x0)))


# -- orderings ---------------------------------------------------------------------------------


def test_chapter4_fields_are_the_printed_ones():
    """(4.139), (4.155)-(4.156) and (4.158) in the Chapter-4 orderings (thesis §4.7.1-§4.7.4)."""
    c, s = sp.cos, sp.sin
    (g1, g2), z = form("wmr_1_1").fields, form("wmr_1_1").symbols
    assert same(g1, [1, 0, 0, 0])
    assert same(g2, [0, c(z[2]) * s(z[0]), c(z[0]), -s(z[2]) * s(z[0])])
    assert same(word_field((g1, g2), (2, (1, 2)), z), [0, -s(z[2]), 0, -c(z[2])])  # g4
    (f1, f2, f3), z = form("underwater_m2").fields, form("underwater_m2").symbols
    assert same(f1, [c(z[1]), s(z[1]) * sp.tan(z[0]), 0, s(z[1]) / c(z[0]), 0, 0])
    assert same(f2, [0, 1, 0, 0, 0, 0])
    assert same(f3, [0, 0, c(z[3]) * c(z[0]), 0, -s(z[0]), s(z[3]) * c(z[0])])
    (g1, g2), z = form("trailer_robot").fields, form("trailer_robot").symbols
    assert same(g1, [c(z[2]) * c(z[1]), s(z[2]), 0, c(z[2]) * s(z[1]),
                     c(z[2]) * s(z[1] - z[4])])
    assert same(g2, [0, 0, 1, 0, 0])
    # fire_truck (Chapter-3 ordering) through its permutation is the catalogue's (4.147).
    t4 = systems.get("fire_truck_ch4")
    fields, symbols = form("fire_truck").fields, form("fire_truck").symbols
    assert [str(v) for v in symbols] == [str(v) for v in t4.symbols]
    for f, g in zip(fields, t4.fields):
        assert same(f, g)


@pytest.mark.parametrize("key", KEYS)
def test_ordering_maps_the_vehicle_velocity(key):
    """z' = G4(z) u4 is the vehicle's x' = G(x) u, permuted (controller I/O in vehicle order)."""
    ex = EXAMPLES[key]
    veh = systems.get(ex.system)
    G4 = form(key).G()
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = rng.uniform(-0.3, 0.3, veh.n)
        u4 = rng.normal(size=veh.m)
        u = ex.ordering.to_vehicle_input(u4)
        np.testing.assert_allclose(G4(ex.ordering.to_chapter4(x)) @ u4,
                                   ex.ordering.to_chapter4(veh.f(x, u)), atol=1e-12)
        np.testing.assert_array_equal(ex.ordering.to_vehicle_state(ex.ordering.to_chapter4(x)), x)


def test_fwd_car_has_the_wmr_1_1_structure_at_the_set_point():
    """Thesis §4.7.1 (docs/thesis/models.md#fwd_car): in z = (phi, theta, x, y) the car's g1, g2,
    [g1,g2], [g2,[g1,g2]] at the set point equal the WMR (1,1)'s in z = (beta, y, theta, x), and
    both S1 first-order approximations are (4.143)."""
    words = (1, 2, (1, 2), (2, (1, 2)))
    values = []
    for key in ("wmr_1_1", "fwd_car"):
        f = form(key)
        zero = dict.fromkeys(f.symbols, 0)
        values.append([np.array(word_field(f.fields, w, f.symbols).subs(zero), float).ravel()
                       for w in words])
    np.testing.assert_array_equal(values[0], values[1])
    np.testing.assert_array_equal(values[0][3], [0, 0, 0, -1])
    z = sp.symbols("a b c")
    assert [list(v) for v in EXAMPLES["fwd_car"].approximations[0].fields(z)] == \
        [list(v) for v in EXAMPLES["wmr_1_1"].approximations[0].fields(z)]


def test_s1_must_be_a_subsystem_and_orderings_must_be_permutations():
    with pytest.raises(ValueError, match="depends on the S2 coordinates"):
        D.Chapter4Form.of(systems.get("wmr_1_1"), Ordering((0, 1, 2, 3), (0, 1)), 3)
    with pytest.raises(ValueError, match="not a permutation"):
        Ordering((0, 0, 1), (0, 1))


# -- S1 approximations (Definition 2, corrections T15, T16) ---------------------------------------


@pytest.mark.parametrize("key,name,brackets", [
    ("wmr_1_1", "ch4", [[0, 1, 0]]),  # (4.143): [f1^, f2^] = d_2
    ("fwd_car", "ch4", [[0, 1, 0]]),
    ("trailer_robot", "ch4", [[0, -1, 0]]),  # (4.162): -d_2
    ("underwater_m2", "ch4", [[0, 0, 0, -1, 0], [0, 0, 0, 0, -1]]),  # correction T16
    ("fire_truck_ch4", "corrected", [[0, 0, 0, -1, 0], [0, 0, 0, 0, 1]]),  # correction T15
])
def test_s1_approximations_are_nilpotent_and_satisfy_definition2(key, name, brackets):
    ex = EXAMPLES[key]
    approx = ex.approximation(name)
    model = D.s1_model(ex, approx, form(key).s1_symbols)
    assert model.step == 2
    assert [list(f) for f in model.basis_fields[model.m:]] == brackets
    table = {"[X1,X2]": f"1*X{model.m + 1}"}
    if len(brackets) == 2:
        table["[X1,X3]"] = "1*X5"
    assert model.table() == table
    assert D.s1_definition2(ex, approx).ok


def test_printed_fire_truck_approximation_is_not_nilpotent_but_declares_the_same_table():
    ex = EXAMPLES["fire_truck_ch4"]
    z = form("fire_truck_ch4").s1_symbols
    printed = ex.approximation("printed")
    with pytest.raises(NotNilpotentError):
        NilpotentModel.from_fields("printed", printed.fields(z), z, ex.basis)
    report = D.s1_definition2(ex, printed)
    assert not report.nilpotent and not report.ok
    # [f1^, f4^] = d_5 for the printed f1^ (correction T15).
    f1 = printed.fields(z)[0]
    f4 = word_field(printed.fields(z), (1, 2), z)
    assert same(word_field((f1, f4), (1, 2), z), [0, 0, 0, 0, 1])
    declared = D.s1_model(ex, printed, z)
    corrected = D.s1_model(ex, ex.approximation("corrected"), z)
    np.testing.assert_array_equal(declared.structure_array, corrected.structure_array)
    with pytest.raises(ValueError, match="valid: corrected, printed"):
        ex.approximation("taylor")


# -- one period of interception on S1 (Theorem 4.2) --------------------------------------------


def _s1_one_period(ctrl, z0, fields=None):
    """``|z^w(T) - z^a(T)|`` on ``S1`` (true fields unless ``fields`` is given)."""
    inner = ctrl.interception
    a = inner.feedback(z0)
    plan = inner.law(inner.to_model @ a)
    if fields is None:
        G = inner.system.G
        xa = inner.feedback.extension.flow(z0, a, inner.T)
    else:
        sym = inner.system.symbols
        Gf = sp.lambdify(sym, sp.Matrix.hstack(*fields).tolist(), "math")
        G = lambda z: np.array(Gf(*z), float)  # noqa: E731
        # The held flow of the approximation's own basis fields with the model coefficients.
        model_ext = Extension(fields, sym, ctrl.example.basis)
        xa = model_ext.flow(z0, inner.to_model @ a, inner.T)
    sol = solve_ivp(lambda t, y: G(y) @ plan(t), (0.0, inner.T), z0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    return float(np.linalg.norm(sol.y[:, -1] - xa))


@pytest.mark.parametrize("key", ["wmr_1_1", "fire_truck_ch4", "underwater_m2", "trailer_robot"])
@pytest.mark.parametrize("solver", ["closed_form", "numeric"])
def test_exact_law_intercepts_on_the_s1_approximation(key, solver):
    ctrl = make(key, solver=solver)
    ex = ctrl.example
    fields = ex.approximations[0].fields(ctrl.interception.system.symbols)
    rng = np.random.default_rng(5)
    errs = [_s1_one_period(ctrl, rng.uniform(-0.5, 0.5, ex.s1_size), fields) for _ in range(8)]
    assert max(errs) < 1e-9


@pytest.mark.parametrize("key", ["wmr_1_1", "fire_truck_ch4", "trailer_robot"])
def test_printed_law_misses_on_the_s1_approximation(key):
    """Correction T9: the printed coefficients miss by order 0.1 - 1 for states of size 0.5."""
    ctrl = make(key, printed=True)
    ex = ctrl.example
    name = ex.approximations[0].name if key != "fire_truck_ch4" else "corrected"
    fields = ex.approximation(name).fields(ctrl.interception.system.symbols)
    rng = np.random.default_rng(5)
    errs = [_s1_one_period(ctrl, rng.uniform(-0.5, 0.5, ex.s1_size), fields) for _ in range(20)]
    assert 0.02 < np.median(errs) < 2.0


def test_printed_fire_truck_fields_do_not_realise_the_declared_table():
    ctrl = make("fire_truck_ch4", approximation="printed")
    fields = ctrl.example.approximation("printed").fields(ctrl.interception.system.symbols)
    rng = np.random.default_rng(6)
    errs = [_s1_one_period(ctrl, rng.uniform(-0.5, 0.5, 5), fields) for _ in range(8)]
    assert np.median(errs) > 1e-3


@pytest.mark.parametrize("key", KEYS)
def test_one_period_error_on_true_s1_vanishes_faster_than_the_state(key):
    """Theorem 4.2 (correction T7): error <= F |z0|^(1 + 1/k), k = 2."""
    ctrl = cached(key)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(6, ctrl.s1))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    scales = np.array([0.2, 0.1, 0.05, 0.025])
    med = [np.median([_s1_one_period(ctrl, s * d) for d in dirs]) for s in scales]
    slope = np.polyfit(np.log(scales), np.log(med), 1)[0]
    assert slope > 1.45


# -- sinusoids (thesis §4.7) ----------------------------------------------------------------------


@pytest.mark.parametrize("key,step,expected", [
    ("wmr_1_1", 0, [0, -0.013, 0, -0.041]),
    ("underwater_m2", 0, [0, 0, -0.034, 0, 0.112, -0.102]),
    ("trailer_robot", 0, [0, 0, 0, -0.064, -0.044]),
    ("trailer_robot", 1, [0, 0, 0, 0, 0.011]),
])
def test_one_period_sinusoid_displacements_from_the_set_point(key, step, expected):
    """Independent check of §4.7.1-§4.7.4 at the printed gains (rho = 1); odd in the gain."""
    s = [st for _, st in cached(key).steps if st][step]
    np.testing.assert_allclose(s.table_vectors[-1], expected, atol=1.5e-3)
    np.testing.assert_allclose(s.table_vectors[0], -s.table_vectors[-1], atol=1e-9)
    assert np.all(np.diff(s.table_displacement) * np.sign(s.full_displacement) > 0)


def test_fire_truck_unit_sinusoid_moves_along_g6():
    """Independent check of §4.7.2: u1 = sin, u2 = cos(2 w t), T = 1: dz5 0.0037, dz6 0.0032."""
    ctrl = make("fire_truck_ch4", T_sinusoid=1.0)
    s = [st for _, st in ctrl.steps if st][0]
    np.testing.assert_allclose(s.table_vectors[-1], [0, 0, 0, 0, 0.0037, 0.0032], atol=1e-4)


def test_wmr_sinusoid_reading_drive_carries_the_base_frequency():
    """Correction T14: with the literal labels (steering k1 sin, drive k2 cos 2wt) the platform
    turns and x barely moves; the implemented reading moves x."""
    ex = EXAMPLES["wmr_1_1"]
    literal = SinusoidPattern("b", (Oscillation(0, 1, "sin", "k1"),
                                    Oscillation(1, 2, "cos", "k2")), "k2", 3, "?", "(4.146)")
    dz = D.sinusoid_displacement(form("wmr_1_1").G(), literal, {"k1": 2.0, "k2": -3.5}, 1.0,
                                 [0, 0, 0, 0.5])
    np.testing.assert_allclose(dz, [0, 0.013, 0.042, -0.0003], atol=1e-3)
    assert abs(cached("wmr_1_1").steps[1][1].full_displacement) > 100 * abs(dz[3])
    assert ex.patterns[0].terms[1].gain == "k1" and ex.patterns[0].terms[1].input == 1


@pytest.mark.parametrize("key,target", [("wmr_1_1", 0.02), ("wmr_1_1", -0.03),
                                        ("trailer_robot", 0.005)])
def test_scaled_sinusoid_lands_the_target_in_one_period(key, target):
    """The scaled gain from the table removes an S2 offset within reach to a few per cent."""
    ctrl = cached(key)
    label, step = [s for s in ctrl.steps if s[1]][-1]
    G4 = form(key).G()
    z0 = np.zeros(ctrl.system.n)
    z0[step.pattern.target] = target
    rho = step.amplitude(target)
    assert abs(rho) < 1
    u = step.inputs(rho)
    sol = solve_ivp(lambda t, z: G4(z) @ u(t), (0.0, step.T), z0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    assert abs(sol.y[step.pattern.target, -1]) < 0.05 * abs(target)


# -- the thesis' parameters that cannot work as printed ----------------------------------------


def test_fixed_gain_sinusoids_cannot_reach_small_eps():
    """Whole periods at the printed gains move x by 0.041 (WMR (1,1), Figs 4.24-4.25): x can
    only take values on that lattice, so the eps loop stalls once eps is below the lattice
    offset; the scaled variant is the working one (test_converges_from_the_thesis_start)."""
    sys = systems.get("wmr_1_1")
    x0 = sys.cases["ch4-wmr11-arbitrary"].x0
    tr = rollout(make("wmr_1_1", sinusoid="fixed", max_step_periods=12), x0)
    assert tr.status == CONTROLLER_FAILURE and "step b did not reach" in tr.reason
    assert float(np.linalg.norm(tr.x_final)) > 1e-3 * float(np.linalg.norm(x0))


def test_fire_truck_gain_needs_a_short_period():
    """k = 3 (thesis) with held C2: the S1 held map is (1 - k T) I at the set point (F F^T = I),
    so T = 1 diverges; our T = 0.5 gives the factor -0.5."""
    fb = cached("fire_truck_ch4").interception.feedback
    assert fb.held_contraction(1.0) == pytest.approx(2.0, abs=1e-12)
    assert fb.held_contraction(0.5) == pytest.approx(0.5, abs=1e-12)


def test_printed_coefficients_do_not_stabilise_s1():
    """interception-thesis (printed (4.145), fixed sinusoids) from the WMR (1,1) thesis start:
    the interception step itself does not converge (correction T9)."""
    sys = systems.get("wmr_1_1")
    c = sys.cases["ch4-wmr11-arbitrary"]
    ctrl = make("wmr_1_1", printed=True, max_step_periods=30)
    tr = rollout(ctrl, c.x0, t_final=40.0)
    assert tr.status != CONVERGED
    assert float(np.linalg.norm(tr.x_final)) > 0.1 * float(np.linalg.norm(c.x0))


# -- closed loops ------------------------------------------------------------------------------


THESIS_STARTS = [("wmr_1_1", "ch4-wmr11-arbitrary"), ("wmr_1_1", "ch4-wmr11-park-up"),
                 ("wmr_1_1", "ch4-wmr11-park-down"), ("fwd_car", "ch2-fig2.9"),
                 ("fire_truck_ch4", "ch4-truck-arbitrary"), ("fire_truck_ch4", "ch4-truck-parking"),
                 ("fire_truck_ch4", "ch4-truck-parking-y"), ("underwater_m2", "ch4-fig4.34"),
                 ("trailer_robot", "ch4-trailer")]


def log_v_rate(ctrl, tr):
    t = np.array([r.t for r in ctrl.records] + [tr.t_final])
    V = np.array([r.V for r in ctrl.records] + [0.5 * float(tr.x_final @ tr.x_final)])
    return float(np.polyfit(t, np.log(V), 1)[0]), V


def check_converged(ctrl, tr, x0):
    assert tr.status == CONVERGED, tr.reason
    assert tr.t_final <= 120.0
    assert np.linalg.norm(tr.x_final) <= 1e-4 * np.linalg.norm(x0)
    rate, V = log_v_rate(ctrl, tr)
    assert rate < 0
    starts = {}
    for r in ctrl.records:
        starts.setdefault(r.cycle, r.V)
    cv = np.array(list(starts.values()))
    # V at cycle starts: a sinusoid step can raise it for one cycle, never over two.
    assert np.all(cv[2:] < cv[:-2])
    eps = np.array([r.eps for r in ctrl.records])
    assert np.all(np.diff(eps) <= 0) and eps[-1] < eps[0]
    diag = tr.diagnostics["interception_error"]
    assert np.isfinite(ctrl.interception_errors).all()
    if len(ctrl.interception_errors):
        assert np.nanmax(diag) == pytest.approx(np.max(ctrl.interception_errors))
    return rate


@pytest.mark.slow
@pytest.mark.parametrize("key,case", THESIS_STARTS)
def test_converges_from_the_thesis_start(key, case):
    sys = systems.get(EXAMPLES[key].system)
    c = sys.cases[case]
    params = {k: v for k, v in c.params.items() if k in D._registry_defaults(EXAMPLES[key], False)}
    ctrl = make(key, **params)
    tr = rollout(ctrl, c.x0)
    check_converged(ctrl, tr, c.x0)


@pytest.mark.slow
@pytest.mark.parametrize("key", KEYS)
def test_converges_from_random_starts_near_the_set_point(key):
    ctrl = cached(key)
    rng = np.random.default_rng(2024)
    for _ in range(3):
        x0 = rng.uniform(-0.2, 0.2, ctrl.system.n)
        tr = rollout(ctrl, x0)
        assert_no_chattering(tr)
        check_converged(ctrl, tr, x0)
        assert np.max(ctrl.interception_errors) < 0.1


def test_fire_truck_orderings_give_the_same_closed_loop():
    """The Chapter-3-ordered fire_truck runs the same controller as fire_truck_ch4."""
    perm = [2, 1, 0, 4, 5, 3]
    x0 = np.array([0.05, 0.1, -0.1, 0.08, 0.05, -0.04])  # fire_truck order
    a = KinematicEnv(systems.get("fire_truck")).rollout(cached("fire_truck"), x0, 4.0, tol=0.0)
    b = KinematicEnv(systems.get("fire_truck_ch4")).rollout(cached("fire_truck_ch4"), x0[perm],
                                                            4.0, tol=0.0)
    np.testing.assert_allclose(a.x_final[perm], b.x_final, atol=1e-8)
    assert a.phase == b.phase


# -- controller contract and parameters ---------------------------------------------------------


def test_mid_period_call_returns_the_command_in_force_and_inputs_are_vehicle_ordered():
    ctrl = make("wmr_1_1")
    x0 = np.array([0.1, 0.2, 0.1, 0.1])  # (x, y, theta, beta)
    ctrl.reset(x0, 0.0)
    cmd = ctrl(0.0, x0)
    assert cmd.phase == "a" and cmd.until == pytest.approx(ctrl.T)
    assert ctrl(0.3, x0 + 0.01) is cmd
    inner = ctrl.interception
    plan = inner.law(inner.to_model @ inner.records[-1].a)  # Chapter-4 inputs (zeta, eta)
    for t in (0.1, 0.4, 0.9):
        np.testing.assert_allclose(cmd.input(t), plan(t)[::-1])  # vehicle (eta, zeta)
    assert set(cmd.diagnostics) >= {"V", "W", "eps", "interception_error"}


def test_continuous_mode_runs():
    ctrl = make("trailer_robot", mode="continuous", substeps=20)
    tr = KinematicEnv(ctrl.system).rollout(ctrl, [0.05, 0.05, 0.02, 0.05, 0.03], 6.0, tol=0.0)
    assert tr.status == "timeout"
    assert np.linalg.norm(tr.x_final) < np.linalg.norm([0.05, 0.05, 0.02, 0.05, 0.03])


@pytest.mark.parametrize("params,match", [
    ({"sinusoid": "smooth"}, "valid: scaled, fixed"),
    ({"solver": "newton"}, "valid: closed_form, numeric"),
    ({"approximation": "taylor"}, "valid: ch4"),
    ({"eps_divisor": 1.0}, "eps_divisor"),
])
def test_bad_parameters_name_the_valid_choices(params, match):
    with pytest.raises(ValueError, match=match):
        make("wmr_1_1", **params)


def test_controller_failure_is_raised_after_max_step_periods():
    ctrl = make("wmr_1_1", max_step_periods=1, eps0=1e-6)
    x0 = np.array([0.1, 0.2, 0.1, 0.1])
    ctrl.reset(x0)
    ctrl(0.0, x0)
    with pytest.raises(ControllerFailure, match="step a did not reach"):
        ctrl(ctrl.T, x0)


# -- registry ------------------------------------------------------------------------------------


def test_entries_cover_every_decomposition_vehicle():
    got = {(e.system, e.name) for e in D.ENTRIES}
    want = {(s, n) for s in ("wmr_1_1", "fwd_car", "fire_truck_ch4", "fire_truck",
                             "underwater_m2", "trailer_robot")
            for n in ("interception", "interception-thesis")}
    assert got == want
    assert all(e.family == "interception" for e in D.ENTRIES)
    wmr = next(e for e in D.ENTRIES if e.system == "wmr_1_1" and e.name == "interception")
    assert {"T", "k", "k1", "k2", "sinusoid", "eps_divisor"} <= set(wmr.defaults)


def test_registered_in_controllers_make():
    if not any(e.system == "trailer_robot" and e.name == "interception"
               for e in controllers.pairs()):
        pytest.skip("decomposition ENTRIES are not yet included in controllers.interception "
                    "(lead: add them to examples.py / __init__.py)")
    ctrl = controllers.make("trailer_robot", "interception", k4=4.0)
    assert isinstance(ctrl, D.DecompositionController)
    assert math.isclose(ctrl.steps[3][1].gains["k4"], 4.0)


# -- the physics backend (docs/interception_decomposition.md "Physics backend") -----------------


def test_gain_k_scales_the_interception_step_and_a_zero_s1_start_never_uses_it():
    """The suspected "k has no effect" on the MuJoCo car: k is the held C2 gain of the S1
    interception step only (a = -k G^T x, thesis (4.4)), so the first extended control scales
    exactly with k; from ch2-fig2.9 (0, 0, 0.5, 0) S1 = (phi, theta, x) is exactly zero, the
    strategy starts in the sinusoid step b and k cannot act until an interception period."""
    x0 = np.array([0.05, 0.1, 0.5, 0.02])
    a = {}
    for k in (1.0, 0.5):
        ctrl = make("fwd_car", k=k, eps0=0.01)  # |z_S1| = 0.11 > eps0: step a runs
        ctrl.reset(x0)
        ctrl(0.0, x0)
        a[k] = ctrl.interception.records[0].a
    assert np.linalg.norm(a[1.0]) > 0.05
    np.testing.assert_allclose(a[0.5], 0.5 * a[1.0], rtol=1e-12)

    start = np.array(systems.get("fwd_car").cases["ch2-fig2.9"].x0)
    commands = []
    for k in (1.0, 0.5):
        ctrl = make("fwd_car", k=k)
        ctrl.reset(start)
        commands.append(ctrl(0.0, start))
        assert ctrl.records[0].kind == "sinusoid" and not ctrl.interception.records
    for s in np.linspace(0.0, 1.0, 7):
        np.testing.assert_array_equal(commands[0].input(s), commands[1].input(s))


def _one_sinusoid_period_on_physics(system, backend):
    """Chapter-4 displacement of one rho = 1 period of step b from the set point on the MuJoCo
    vehicle, with ``backend``'s parameters, and the ideal-model table's."""
    import envs

    ctrl = controllers.make(system, "interception", backend=backend)
    step = [st for _, st in ctrl.steps if st][0]
    u4 = step.inputs(1.0)
    tr = envs.make(system, "mujoco").drive(lambda t: ctrl.ordering.to_vehicle_input(u4(t)),
                                           np.zeros(ctrl.system.n), step.T)
    return ctrl.ordering.to_chapter4(tr.x_final), step.table_vectors[-1], step.pattern.target


@pytest.mark.slow
def test_car_sinusoid_at_the_ideal_gains_is_not_followed_by_the_torque_limited_car():
    """The defect behind the car's physics failure: k1 = 2 m/s at T = 1 needs 12.6 m/s^2 (the
    drive gives about 5.7), so one period leaves x 40 cm off and y moves the wrong way; the
    sampled k1 = 0.7, T_sinusoid = 2 lands y within 5 % of the ideal table's displacement
    and x within 1 cm."""
    z, ideal, target = _one_sinusoid_period_on_physics("fwd_car", "kinematic")
    assert abs(z[2]) > 0.2 and abs(z[target] - ideal[target]) > 0.5 * abs(ideal[target])
    z, ideal, target = _one_sinusoid_period_on_physics("fwd_car", "mujoco")
    assert abs(ideal[target]) > 0.04
    assert abs(z[target] - ideal[target]) < 0.05 * abs(ideal[target])
    assert np.all(np.abs(z[:3]) < 0.01)


@pytest.mark.parametrize("system", ["fwd_car", "trailer_robot", "fire_truck"])
def test_sampled_defaults_keep_inputs_within_what_the_drives_follow(system):
    """Sampled sinusoid speeds of the cars ask for at most 2.2 m/s^2 (their drives give about
    5.7 m/s^2), the fire truck's for pi m/s^2, steering excursions stay below the 1 rad limit (trailer: below the
    jackknife angle atan(l/d) = 0.785 rad), and the held map stays stable (k T < 2)."""
    ctrl = controllers.make(system, "interception", backend="mujoco")
    assert ctrl.interception.feedback.held_contraction(ctrl.T) < 1.0
    m = ctrl.system.m
    for _, step in [s for s in ctrl.steps if s[1]]:
        tau = np.linspace(0.0, step.T, 2001)
        u = np.array([step.inputs(1.0)(s) for s in tau])
        excursion = np.cumsum(u, axis=0) * (tau[1] - tau[0])
        vehicle_u = np.array([ctrl.ordering.to_vehicle_input(r) for r in u])
        vehicle_excursion = np.array([ctrl.ordering.to_vehicle_input(r) for r in excursion])
        drive = {"fwd_car": 1, "trailer_robot": 0, "fire_truck": 2}[system]
        accel = np.abs(np.diff(vehicle_u[:, drive])) / (tau[1] - tau[0])
        # the acceleration the vehicles follow open loop (docs/guiding/combined.md): the cars'
        # limit, and the fire truck's unit sinusoid (w1 = sin(pi t), pi m/s^2).
        assert accel.max() <= {"fire_truck": math.pi}.get(system, 2.2) + 1e-2
        steering = [j for j in range(m) if j != drive]
        limit = 0.785 if system == "trailer_robot" else 1.0
        assert np.abs(vehicle_excursion[:, steering]).max() < limit


@pytest.mark.slow
def test_car_interception_periods_at_half_speed_park_a_draw_the_printed_period_walks_downhill():
    """Tuning draw 0 of seed 1000 under every perturbation at moderate (a 3-5 deg grade among
    them): with the default's interception period T = 1 s the periods of step ``a`` ask the
    torque-limited drive to reverse at full speed every half period, the car walks down the
    grade and step ``a`` never ends (``controller_failure``); the sampled T = 2 s, k = 0.5
    (the same held map, k T = 1) parks it (docs/robustness/mechanisms.md, section 4)."""
    from experiments.sweep_run import SweepConfig, run_one

    cfg = dict(system="fwd_car", controller="interception", family="all", magnitude=0.5, n=1,
               seed=1000, case="parallel", t_final=120.0)
    assert controllers.make("fwd_car", "interception", backend="mujoco").T == 2.0
    printed = run_one(SweepConfig(**cfg, params={"T": 1.0, "k": 1.0}), 0)
    assert printed["status"] == "controller_failure", printed["reason"]
    assert "step a did not reach eps" in printed["reason"]
    assert run_one(SweepConfig(**cfg), 0)["parked"]


PHYSICS_STARTS = [("fwd_car", "ch2-fig2.9", 60.0),
                  ("trailer_robot", "ch4-trailer", 90.0), ("trailer_robot", "parallel", 90.0),
                  ("fire_truck", "ch3-fig3.23", 90.0), ("fire_truck", "parallel", 90.0)]


@pytest.mark.slow
@pytest.mark.parametrize("system,case,t_final", PHYSICS_STARTS)
def test_parks_the_mujoco_vehicle_with_the_sampled_defaults(system, case, t_final):
    """Nominal physics parking (docs/physics_parking.md): within 2 cm in every position and
    1 deg in every angle, ``tol`` = 1 deg held for 0.2 s."""
    import envs
    from experiments import scenarios
    from experiments.tables.physics_parking import within_threshold

    x0 = (scenarios.parking_cases(system)["parallel"] if case == "parallel"
          else systems.get(system).cases[case].x0)
    ctrl = controllers.make(system, "interception", backend="mujoco")
    tr = envs.make(system, "mujoco").rollout(ctrl, np.array(x0, float), t_final,
                                             tol=math.radians(1.0))
    assert tr.status == CONVERGED, tr.reason
    assert within_threshold(system, tr.x_final)


def test_a_singular_held_prediction_is_a_controller_failure():
    """x' = x^2 (the held extended flow of a one-word extension) blows up at t = 1 from x = 1:
    the prediction over a period T = 2 does not exist, and the controller that needs it
    cannot go on: ControllerFailure (the runners' controller_failure), not a bare error."""
    from envs.control import ControllerFailure

    x = sp.Symbol("x")
    ext = Extension([sp.Matrix([x ** 2])], [x], (1,))
    assert ext.flow(np.array([1.0]), np.array([1.0]), 0.5)[0] == pytest.approx(2.0, rel=1e-9)
    with pytest.raises(ControllerFailure, match="held extended flow failed"):
        ext.flow(np.array([1.0]), np.array([1.0]), 2.0)


def test_the_sinusoid_tables_are_computed_once_per_process_and_are_the_integrations():
    """Every run of a sweep builds its controller again; the one-period displacement tables
    (most of the construction) come from a per-process cache, equal to integrating them."""
    from controllers.interception import decomposition as D

    D._displacement_table.cache_clear()
    a = controllers.make("trailer_robot", "interception")
    b = controllers.make("trailer_robot", "interception")
    info = D._displacement_table.cache_info()
    assert info.misses == len([s for _, s in a.steps if s is not None]) and info.hits >= 1
    for (_, sa), (_, sb) in zip(a.steps, b.steps):
        if sa is None:
            continue
        assert sa.table_vectors is not sb.table_vectors  # each controller owns its table
        G = D.Chapter4Form.of(systems.get("trailer_robot"), a.example.ordering,
                              a.example.s1_size).G()
        np.testing.assert_array_equal(
            sa.table_vectors, D._tabulated(G, sa.pattern, sa.gains, sa.T, 5))
