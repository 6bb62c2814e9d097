"""Guiding functions combined with sinusoidal steering (thesis §3.6).

Sinusoid-combined strategies must reach ||x|| <= 1e-6; thesis cases by name.
"""

from __future__ import annotations

import numpy as np
import pytest
from chatter import assert_no_chattering

import controllers
import envs
from controllers.guiding.combined import make_strategy
from envs import systems
from envs.trajectory import CONVERGED


def _run(name, x0, t_final=600.0, tol=1e-6, **params):
    ctrl = controllers.make(name, "guiding", **params)
    tr = envs.make(name, "kinematic").rollout(ctrl, x0, t_final, tol=tol)
    return tr, ctrl


def _starts(name, scale, k=20, seed=0):
    rng = np.random.default_rng(seed)
    n = systems.get(name).n
    return [rng.uniform(-scale, scale, size=n) for _ in range(k)]


@pytest.mark.parametrize("x0", [(1.0, 1.0, 1.0, 0.5, 0.5, 0.5), (0.5, -0.3, 0.8, -0.2, 0.4, 1.0)])
def test_underwater_m2_reaches_the_origin(x0):
    """Independent check (9-step analogue): 1e-7 at t = 18.1 / 23.4. Our m-function version zeroes
    the yaw first (e1) and then makes the pi/6 excursions, so it takes longer (t = 37.8 /
    39.6) but lands to 1e-13 in two cycles."""
    tr, ctrl = _run("underwater_m2", x0, tol=1e-7)
    assert tr.status == CONVERGED, tr.reason
    assert np.linalg.norm(tr.x_final) <= 1e-7
    assert ctrl.cycles == 2
    assert tr.t_final < 45.0
    assert {"1", "2b", "2c", "2d"} <= set(tr.phase)
    # the yaw moves are sinusoids: inside 2b the roll/pitch inputs vary continuously
    in_2b = [k for k, p in enumerate(tr.phase) if p == "2b"]
    assert np.ptp(tr.u[in_2b, 1]) > 0.9


def test_underwater_m2_case_by_name():
    case = systems.get("underwater_m2").cases["ch3-fig3.17"]
    tr, _ = _run("underwater_m2", case.x0, tol=1e-7, T=case.params["T"])
    assert tr.status == CONVERGED, tr.reason


def test_fire_truck_two_function_with_sinusoids():
    case = systems.get("fire_truck").cases["ch3-fig3.23"]
    tr, ctrl = _run("fire_truck", case.x0, T=case.params["T"])
    assert tr.status == CONVERGED, tr.reason
    assert np.linalg.norm(tr.x_final) <= 1e-6
    assert ctrl.cycles <= 4


@pytest.mark.slow
def test_trailer_robot_arbitrary_start():
    case = systems.get("trailer_robot").cases["ch3-trailer-arbitrary"]
    tr, ctrl = _run("trailer_robot", case.x0, t_final=800.0, **case.params)
    assert tr.status == CONVERGED, tr.reason
    assert np.linalg.norm(tr.x_final) <= 1e-6


@pytest.mark.parametrize("case", ["ch3-trailer-park-up", "ch3-trailer-park-down"])
def test_trailer_robot_parking(case):
    """Parallel parking from y = +-1 (T = 1.5): removing y along [g1,[g1,g2]] turns the
    trailer by about -+0.8 rad; the pair (g4, g1) then realigns it. Mirror-symmetric runs."""
    c = systems.get("trailer_robot").cases[case]
    tr, ctrl = _run("trailer_robot", c.x0, t_final=600.0, **c.params)
    assert tr.status == CONVERGED, tr.reason
    assert np.linalg.norm(tr.x_final) <= 1e-6
    assert ctrl.cycles <= 10
    assert tr.t_final < 120.0


@pytest.mark.slow
@pytest.mark.parametrize("name,scale,tol", [("underwater_m2", 0.6, 1e-7), ("fire_truck", 0.3, 1e-6),
                                            ("trailer_robot", 0.4, 1e-6)])
def test_random_starts(name, scale, tol):
    for x0 in _starts(name, scale):
        tr, _ = _run(name, x0, tol=tol)
        assert_no_chattering(tr)
        assert tr.status == CONVERGED, f"{x0}: {tr.reason}"


def test_motion_parameters_reach_the_sinusoids():
    sys_ = systems.get("trailer_robot")
    ctrl = make_strategy(sys_, T=1.5, k1=2.0, k2=3.0)
    periods = {m.base.T for m in ctrl._c.motions.values()}
    assert periods == {1.5}
    coefficients = sorted(round(m.base.coefficient, 3) for m in ctrl._c.motions.values())
    assert coefficients == [-0.179, 0.128]  # per-period (3.128), (3.129) at T = 1.5
    with pytest.raises(ValueError, match="no combined strategy"):
        make_strategy(systems.get("unicycle"))


def test_an_interrupted_bracket_motion_resumes_as_a_new_motion():
    """Trailer robot, e1 with the sampled tolerance: a [g1,g2] period aimed at x4 = 0 from
    x4 = 0.01, then a [g1,[g1,g2]] period, then [g1,g2] again at x4 = 0.02. The returning
    motion must not be judged against its period of before the interruption (0.01 -> 0.02
    would be a wrong-way period and halve its amplitude)."""
    strategy = make_strategy(systems.get("trailer_robot"), tol=5e-3, eps=5e-5)
    g3, g4 = 2, 3  # direction indices of [g1,g2] and [g1,[g1,g2]]
    x4 = lambda z: z[3] - z[0] * z[2]  # noqa: E731 - lambda_g3 of the data
    y = lambda z: z[1] - z[0] * z[3] + z[0] ** 2 * z[2] / 2  # noqa: E731 - lambda_g4
    first = strategy._virtual_step(0.0, np.array([0.0, 0.5, 0.0, 0.01, 0.0]), g3, x4, 0.0, "1")
    other = strategy._virtual_step(first.until, np.array([0.0, 0.5, 0.0, 0.0, 0.0]), g4, y,
                                   0.0, "1")
    strategy._virtual_step(other.until, np.array([0.0, 0.5, 0.0, 0.02, 0.0]), g3, x4, 0.0, "1")
    assert strategy._c.motions[g3]._halvings == 0
    # the same two readings without an interruption are a wrong-way period: one halving
    straight = make_strategy(systems.get("trailer_robot"), tol=5e-3, eps=5e-5)
    first = straight._virtual_step(0.0, np.array([0.0, 0.5, 0.0, 0.01, 0.0]), g3, x4, 0.0, "1")
    straight._virtual_step(first.until, np.array([0.0, 0.5, 0.0, 0.02, 0.0]), g3, x4, 0.0, "1")
    assert straight._c.motions[g3]._halvings == 1


def _backward_2c_hitch(y0: float, x6: float, e: float) -> float:
    """|h| at the end of a Step 2c at cab heading ``e`` (steering at zero) that brings ``y``
    from ``y0`` to zero, by integrating the fire truck's drive field ``g3`` ((3.110))."""
    from scipy.integrate import solve_ivp

    import sympy as sp

    system = systems.get("fire_truck")
    g3 = sp.lambdify(system.symbols, list(system.fields[2]), modules="math")

    def rhs(_s, z):  # w1 = -1: backward (y' = tan(e) x' < 0 for y0 > 0, e > 0)
        x, y, th1 = z
        dz = g3(0.0, 0.0, x, y, e, th1)
        return [-dz[2], -dz[3], -dz[5]]

    hit = lambda _s, z: z[1]
    hit.terminal = True
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, y0, x6], events=hit, rtol=1e-10, atol=1e-12)
    return abs(e - sol.y[2, -1])


@pytest.mark.parametrize("y0,x6", [(0.5, 0.0), (0.54, 0.011), (0.3, -0.1), (0.1, 0.05)])
def test_fire_truck_jackknife_margin_turns_the_cab_where_the_backward_2c_would_jackknife(y0, x6):
    from controllers.guiding.combined import fire_truck_data
    from controllers.guiding.m_function_numerics import compile_numerics

    system = systems.get("fire_truck")
    e = min(0.4, 2.0 * y0)
    h_end = _backward_2c_hitch(y0, x6, e)
    p = [0.0, 0.0, 0.0, y0, 0.0, x6]
    for margin in (h_end - 0.02, h_end + 0.02):
        comp = compile_numerics(system, fire_truck_data(system, jackknife_margin=margin), None)
        cab_sign, trailer_sign = (f(p) for f in comp.pair_sign)
        # the closed form of the docstring agrees with the integrated field within 0.02 rad
        assert cab_sign == (-1.0 if margin < h_end else 1.0)
        assert np.sign(trailer_sign) == np.sign(x6)
    thesis = compile_numerics(system, fire_truck_data(system), None)
    assert thesis.pair_sign == [None, None]  # the thesis' strategy: every 2b with +1


@pytest.mark.parametrize("compensate", [True, False])
def test_fire_truck_y_compensation_decides_where_the_y_pairs_2c_ends(compensate):
    """A 2b during which ``y`` fell by 0.15 while the cab turned by 0.4 (a truck rolling back
    on a grade, ``y' = tan(x5) x'``): with the compensation the 2c aims at ``y = rho dlam =
    -0.15`` and goes on through ``y = 0``; without it, the 2c ends at ``y = 0``."""
    system = systems.get("fire_truck")
    strategy = make_strategy(system, y_compensation=compensate)
    p = np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.0])  # an impasse point: Step 1 has nothing to do
    strategy.reset(p)
    assert strategy(0.0, p).phase == "2b"
    rolled = np.array([0.0, 0.0, -0.5, 0.35, 0.4, 0.0])  # the cab at its excursion 0.4
    cmd = strategy(10.0, rolled)
    assert cmd.phase == "2c" and cmd.u[2] < 0.0  # backward: y > 0 at a positive cab heading
    at_zero = np.array([0.0, 0.0, -1.35, 0.0, 0.4, -0.5])
    assert strategy(11.0, at_zero).phase == ("2c" if compensate else "2d")


@pytest.mark.parametrize("x1,reach,drive_first", [(1.5, 0.3, True), (1.5, None, False),
                                                 (0.2, 0.3, False)])
def test_trailer_bracket_reach_drives_to_where_lambda_is_privileged(x1, reach, drive_first):
    """The steering at zero and ``x4 - x1 x3 = x4 = 0.05`` to be removed by the bracket
    ``[g1,g2]``: the thesis' e1 starts its sinusoid wherever ``x1`` is. With ``bracket_reach``
    and ``|x1|`` beyond it, the drive (g1, the unit drive towards ``L_{g1} V_B = 0``) goes
    first; within the reach e1 is the thesis' own."""
    system = systems.get("trailer_robot")
    strategy = make_strategy(system, tol=5e-3, eps=5e-5, bracket_reach=reach)
    x = np.array([x1, 0.0, 0.0, 0.05, 0.0])
    strategy.reset(x)
    cmd = strategy(0.0, x)
    assert cmd.phase == "1"
    u = cmd.input(0.0, x)
    if drive_first:
        assert u[1] == 0.0 and u[0] == -1.0  # the drive alone, back towards x1 = 0
    else:
        assert cmd.until is not None  # a bracket period: a sinusoid of both inputs
    # the drive keeps lambda_A: with x3 = 0 the drive moves neither x3 nor x4 - x1 x3
    g1 = np.asarray(system.G(x))[:, 0]
    assert g1[2] == 0.0 and g1[3] == 0.0


def test_bracket_reach_is_validated_and_off_on_the_ideal_model():
    system = systems.get("trailer_robot")
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="bracket_reach must be None or positive"):
            make_strategy(system, bracket_reach=bad)
    with pytest.raises(ValueError, match="declares none"):
        make_strategy(systems.get("fire_truck"), bracket_reach=0.3)
    assert controllers.make("trailer_robot", "guiding").bracket_reach is None
