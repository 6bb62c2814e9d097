"""Chapter 2 guiding-functions strategies (thesis Chapter 2) on the ideal model.

Specifications, by thesis case: the unicycle's dead-beat run ch2-fig2.1 (§2.4), the rectified
extension of the car (§2.5), the car's original strategy with the independent check's values
(§2.6.1) and the simplified parallel parking (§2.6.2); then the practicalities (bounds, Remark 2.3
scaling, cycle bound, disturbance re-entry).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from chatter import assert_no_chattering

import controllers
import envs
from controllers.guiding.car import (
    CarOriginalStrategy,
    CarParallelParking,
    car_inputs,
    car_state_to_extension,
    extension_system,
)
from controllers.guiding.rectified_form import RectifiedFormStrategy
from controllers.guiding.steps import Practicalities, split_practicalities
from envs import systems

UNICYCLE = systems.get("unicycle")
CAR = systems.get("fwd_car")

# Start "(0, 0, 1, 0)" of the independent check of §2.6.1, in the catalogue order
# (phi, x, y, theta): y = 1 ("y goes from +1 to -1", "e2b ends at (x, y) = (-0.88, 0)").
# The catalogue case ch2-fig2.5 holds (0, 1, 0, 0) (x = 1), from which Subalgorithm 1 alone
# parks the car; see docs/guiding/chapter2.md.
CAR_SPEC_START = (0.0, 0.0, 1.0, 0.0)
CAR_SPEC_START_2 = (0.3, 0.4, 0.5, 0.2)
# Parallel-parking starts of the independent check of §2.6.2, same order.
PARALLEL_STARTS = [(0.0, 0.0, 0.5, 0.0), (0.3, 0.4, 0.5, 0.2), (0.0, 0.0, -0.4, 0.0),
                   (0.5, -1.0, 2.0, 1.0)]


def run(system, controller, x0, t_final=500.0, tol=1e-9):
    return envs.make(system, "kinematic").rollout(controller, np.asarray(x0, dtype=float),
                                                  t_final, tol=tol)


def phase_sequence(traj) -> list[str]:
    seq = [traj.phase[0]]
    for _, _, new in traj.phase_changes():
        seq.append(new)
    return seq


def entry_times(traj) -> dict[str, float]:
    """Time at which each phase first starts."""
    out = {traj.phase[0]: float(traj.t[0])}
    for t, _, new in traj.phase_changes():
        out.setdefault(new, t)
    return out


def unicycle_random_starts(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-3, 3, n),
                            rng.uniform(-3, 3, n)])


CAR_START_REGION = ((-1.2, 1.2), (-2.0, 2.0), (-2.0, 2.0), (-math.pi, math.pi))
"""The car's random-start region, (phi, x, y, theta): steering up to 1.2 rad (69 deg, inside
the domain |phi| < pi/2), position within two wheelbases, any heading; both signs of every
state (docs/guiding/chapter2.md)."""


def car_random_starts(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(lo, hi, n) for lo, hi in CAR_START_REGION])


def cycle_masks(ctrl, traj) -> list[np.ndarray]:
    """Samples of each cycle: from its entry into Step 2 up to the next entry (or the end)."""
    starts = [h.t for h in ctrl.history] + [math.inf]
    return [(traj.t >= a) & (traj.t <= b) for a, b in zip(starts, starts[1:])]


def switches_per_cycle(ctrl, traj) -> list[int]:
    """Guard switches between consecutive entries into Step 2 (the last: up to the end)."""
    starts = [h.t for h in ctrl.history] + [math.inf]
    sw = np.asarray(traj.switch_times)
    return [int(np.sum((sw >= a) & (sw < b))) for a, b in zip(starts, starts[1:])]


# ----------------------------------------------------------------------------------------
# Unicycle (thesis §2.3-§2.4)
# ----------------------------------------------------------------------------------------


def test_unicycle_ch2_fig21_is_dead_beat_through_the_thesis_phases():
    case = UNICYCLE.cases["ch2-fig2.1"]
    alpha = case.params["alpha"]
    ctrl = controllers.make("unicycle", "guiding", alpha=alpha)
    traj = run(UNICYCLE, ctrl, case.x0, t_final=50.0)
    assert traj.status == "converged" and np.linalg.norm(traj.x_final) <= 1e-9
    assert phase_sequence(traj) == ["1", "2b", "2c", "2d"]
    # Closed forms of the unit-control path: Step 1 turns (1 s) and backs up; T is reached at
    # t = 4 - sin 1 at (0, 0, 2 + cos 1); 2b turns by pi/2; 2c drives 2 + cos 1; 2d turns back.
    t_T = 4.0 - math.sin(1.0)
    y_p = 2.0 + math.cos(1.0)
    starts = entry_times(traj)
    assert starts["2b"] == pytest.approx(t_T, abs=1e-6)            # independent check 3.158
    assert starts["2c"] == pytest.approx(t_T + math.pi / 2, abs=1e-6)  # 4.729
    assert starts["2d"] == pytest.approx(t_T + math.pi / 2 + y_p, abs=1e-6)  # 7.270
    assert traj.t_final == pytest.approx(t_T + math.pi + y_p, abs=1e-6)  # 8.840
    # The independent check's values (printed to three decimals, truncated).
    for got, spec in [(starts["2b"], 3.158), (starts["2c"], 4.729), (starts["2d"], 7.270),
                      (traj.t_final, 8.840)]:
        assert abs(got - spec) < 1e-3
    # One cycle; the T point and the bracket exit of 2b (heading pi/2, V below alpha V(p)).
    assert len(ctrl.history) == 1
    np.testing.assert_allclose(ctrl.history[0].p, (0.0, 0.0, y_p), atol=1e-9)
    k = int(np.searchsorted(traj.t, starts["2c"]))
    assert traj.x[k, 0] == pytest.approx(math.pi / 2, abs=1e-9)
    assert traj.diagnostics["V"][k] < alpha * ctrl.history[0].V
    # V decreases in every phase but 2b (the properties of thesis §2.3).
    for name in ("1", "2c", "2d"):
        V = traj.diagnostics["V"][[i for i, p in enumerate(traj.phase) if p == name]]
        assert np.all(np.diff(V) <= 1e-12), name


def test_unicycle_random_starts_dead_beat_above_threshold_else_thesis_contraction():
    """30 seeded starts: all reach T; dead-beat iff 2b can reach the bracket exit.

    2b ends on the bracket (heading pi/2) when (alpha - 1) y_p^2 >= (pi/2)^2; otherwise on
    V = alpha V(p) at heading a = sqrt(alpha - 1)|y_p|, and the cycle maps y_p to
    y_p cos^2(a) exactly (2c to the foot of the perpendicular, 2d, Step 1 back to x = 0):
    convergence (Theorem 2.1) but not in finite time.
    """
    alpha = 10.0
    threshold = math.pi / (2 * math.sqrt(alpha - 1))
    n_dead_beat = n_asymptotic = 0
    for x0 in unicycle_random_starts(30, seed=20240611):
        ctrl = controllers.make("unicycle", "guiding", alpha=alpha, max_cycles=6)
        traj = run(UNICYCLE, ctrl, x0, t_final=500.0)
        assert_no_chattering(traj)
        assert ctrl.history, f"Step 1 did not reach T from {x0}"
        y = [h.p[2] for h in ctrl.history]
        if abs(y[0]) >= threshold:
            n_dead_beat += 1
            assert traj.status == "converged", (x0, traj.reason)
            assert np.linalg.norm(traj.x_final) <= 1e-9 and len(ctrl.history) == 1
        else:
            n_asymptotic += 1
            assert traj.status == "controller_failure" and "6 cycles" in traj.reason
            for a, b in zip(y, y[1:]):
                predicted = a * math.cos(math.sqrt(alpha - 1) * abs(a)) ** 2
                assert b == pytest.approx(predicted, rel=1e-8, abs=1e-12)
            V = [h.V for h in ctrl.history]
            assert all(v2 < v1 for v1, v2 in zip(V, V[1:]))
    assert n_dead_beat + n_asymptotic == 30  # the split is in docs/guiding/chapter2.md


def test_unicycle_random_starts_all_dead_beat_with_large_alpha():
    for x0 in unicycle_random_starts(30, seed=20240611):
        ctrl = controllers.make("unicycle", "guiding", alpha=1e4)
        traj = run(UNICYCLE, ctrl, x0, t_final=100.0)
        assert_no_chattering(traj)
        assert traj.status == "converged", (x0, traj.reason)
        assert np.linalg.norm(traj.x_final) <= 1e-9
        assert len(ctrl.history) == 1


def test_start_slightly_off_the_impasse_set_runs_step1_first():
    ctrl = controllers.make("unicycle", "guiding")
    traj = run(UNICYCLE, ctrl, (1e-4, -2e-4, 2.0), t_final=50.0)
    assert traj.status == "converged"
    assert phase_sequence(traj) == ["1", "2b", "2c", "2d"]


# ----------------------------------------------------------------------------------------
# Practicalities
# ----------------------------------------------------------------------------------------


def switch_states(traj) -> tuple[np.ndarray, np.ndarray]:
    ts = np.array(traj.switch_times)
    xs = np.array([traj.x[int(np.searchsorted(traj.t, t))] for t in ts])
    return ts, xs


def test_input_bounds_scale_the_inputs_so_the_path_is_only_retimed():
    x0 = UNICYCLE.cases["ch2-fig2.1"].x0
    free = run(UNICYCLE, controllers.make("unicycle", "guiding"), x0, 50.0)
    bounded = run(UNICYCLE, controllers.make("unicycle", "guiding", input_bounds=(0.5, 0.25)),
                  x0, 200.0)
    assert bounded.status == "converged"
    assert phase_sequence(bounded) == phase_sequence(free)
    t_free, x_free = switch_states(free)
    t_bnd, x_bnd = switch_states(bounded)
    np.testing.assert_allclose(x_bnd, x_free, atol=1e-9)  # same switching points
    assert np.all(np.abs(bounded.u) <= np.array([0.5, 0.25]) + 1e-15)
    # Each phase slows by its own factor: Step 1 (u1 = u2 = -1) and 2c by 0.25, turns by 0.5.
    d_free, d_bnd = np.diff(np.r_[0.0, t_free]), np.diff(np.r_[0.0, t_bnd])
    np.testing.assert_allclose(d_bnd / d_free, [4.0, 4.0, 2.0, 4.0, 2.0], rtol=1e-9)
    # Scaled, not clipped: Step 1 keeps the direction (-1, -1).
    k = bounded.phase.index("1")
    np.testing.assert_allclose(bounded.u[k], (-0.25, -0.25))


def test_speed_scaling_by_V_keeps_the_path_and_slows_near_the_goal():
    x0 = UNICYCLE.cases["ch2-fig2.1"].x0
    free = run(UNICYCLE, controllers.make("unicycle", "guiding"), x0, 50.0)
    scaled_ctrl = controllers.make("unicycle", "guiding", speed_scaling="V", scale_period=0.05)
    scaled = run(UNICYCLE, scaled_ctrl, x0, 40.0)
    t_free, x_free = switch_states(free)
    t_s, x_s = switch_states(scaled)
    # Remark 2.3: same geometry; the final turn x1' = -x1^2/2 only approaches 0 (asymptotic).
    np.testing.assert_allclose(x_s[:4], x_free[:4], atol=1e-8)
    # Step 1 runs with V >= 3.2 (faster than unit controls); the final turn never ends.
    assert t_s[0] < t_free[0]
    assert scaled.status == "timeout" and scaled.phase[-1] == "2d"
    u = scaled.u[:-1]
    np.testing.assert_allclose(np.abs(u).max(axis=1)[1:20],
                               scaled.diagnostics["V"][1:20], rtol=1e-12)


def test_cycle_bound_gives_controller_failure():
    # From (0, 0, 0.3) in T with alpha = 10, 2b ends on V = alpha V(p) every cycle (|y| < pi/6).
    ctrl = controllers.make("unicycle", "guiding", alpha=10.0, max_cycles=4)
    traj = run(UNICYCLE, ctrl, (0.0, 0.0, 0.3), t_final=500.0)
    assert traj.status == "controller_failure"
    assert "4 cycles" in traj.reason
    assert len(ctrl.history) == 5 and ctrl.cycle == 4


def test_disturbance_during_step2_reenters_step1():
    ctrl = RectifiedFormStrategy(UNICYCLE, alpha=10.0)
    x = np.array([0.0, 0.0, 2.0])
    ctrl.reset(x)
    assert ctrl(0.0, x).phase == "2b"
    assert ctrl(0.5, np.array([0.5, 0.0, 2.0])).phase == "2b"      # the turn itself
    pushed = ctrl(0.6, np.array([0.6, 0.05, 2.0]))                   # position pushed
    assert pushed.phase == "1" and ctrl.restarts == 1
    np.testing.assert_allclose(pushed.u, (-1.0, -1.0))


def sampled_loop(ctrl, system, x0, dt, t_final, push_at=None, push=None):
    """A physics-like loop: call every dt, ignore guards, RK4 in between; one push."""
    ctrl.reset(np.asarray(x0, float))
    x, t = np.asarray(x0, float).copy(), 0.0
    phases = []
    pushed = False
    while t < t_final:
        if push_at is not None and not pushed and phases and phases[-1][1] == push_at:
            x = x + np.asarray(push)
            pushed = True
        cmd = ctrl(t, x)
        phases.append((t, cmd.phase))
        if cmd.phase == "done":
            break
        u = cmd.input(t)
        f = lambda z: system.G(z) @ u
        k1 = f(x); k2 = f(x + dt / 2 * k1); k3 = f(x + dt / 2 * k2); k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    return x, phases


def test_sampled_loop_with_a_push_off_the_manoeuvre_practically_stabilises():
    practical = Practicalities(impasse_tol=5e-3, eps=1e-5, disturbance_tol=1e-3)
    ctrl = RectifiedFormStrategy(UNICYCLE, alpha=10.0, practical=practical)
    x, phases = sampled_loop(ctrl, UNICYCLE, UNICYCLE.cases["ch2-fig2.1"].x0, 1e-3, 40.0,
                             push_at="2b", push=(0.0, 0.3, -0.2))
    names = [p for _, p in phases]
    first_2b = names.index("2b")
    assert "1" in names[first_2b:]  # re-entered Step 1 after the push
    assert ctrl.restarts == 1
    assert names[-1] == "done" and np.linalg.norm(x) <= math.sqrt(2 * 2e-5)


def test_rectified_form_is_checked():
    with pytest.raises(ValueError, match="rectified form"):
        RectifiedFormStrategy(systems.get("brockett"))
    with pytest.raises(ValueError, match="alpha"):
        RectifiedFormStrategy(UNICYCLE, alpha=1.0)
    with pytest.raises(ValueError, match="speed_scaling"):
        Practicalities(speed_scaling="fast")


# ----------------------------------------------------------------------------------------
# Control deficiency two: the car's rectified extension (thesis §2.5)
# ----------------------------------------------------------------------------------------


def test_extension_2_84_rectifies_the_extended_car():
    ext = extension_system()
    rng = np.random.default_rng(3)
    f3 = lambda xi: np.array([0.0, 0.0, 0.0, 1.0 / math.cos(xi[0]) ** 2])
    for _ in range(20):
        xi = np.array([rng.uniform(-1.2, 1.2), *rng.uniform(-2, 2, 2), rng.uniform(-3, 3)])
        u = rng.uniform(-1, 1, 3)
        v1, v2, v3 = car_inputs(xi, u)
        xi_dot = CAR.G(xi) @ (v1, v2) + f3(xi) * v3
        z_dot = ext.G(car_state_to_extension(xi)) @ u
        np.testing.assert_allclose(car_state_to_extension(xi_dot), z_dot, atol=1e-12)


def test_chapter2_strategy_on_the_extension_is_dead_beat_along_theta():
    ext = extension_system()
    ctrl = RectifiedFormStrategy(ext, alpha=10.0)
    z0 = car_state_to_extension(np.array(CAR_SPEC_START))
    traj = run(ext, ctrl, z0, t_final=20.0)
    assert traj.status == "converged"
    assert phase_sequence(traj) == ["2b", "2c", "2d"]
    assert traj.diagnostics["index"][0] == 2.0  # Step 2a picks theta (thesis §2.6.1)
    # 2b: theta to pi/2 (bracket exit), 2c: drive y from 1 to 0, 2d: theta back.
    assert traj.t_final == pytest.approx(math.pi + 1.0, abs=1e-9)


# ----------------------------------------------------------------------------------------
# Car: original strategy (thesis §2.6.1)
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "x0, N, spec_V",
    [(CAR_SPEC_START, 5, 1.6e-2), (CAR_SPEC_START, 20, 8.3e-4), (CAR_SPEC_START, 50, 1.3e-4),
     (CAR_SPEC_START_2, 5, 5.7e-2), (CAR_SPEC_START_2, 20, 1.0e-3),
     (CAR_SPEC_START_2, 50, 4.3e-5)],
)
def test_car_original_V_after_one_cycle_matches_spec_check(x0, N, spec_V):
    # The independent checks are of the printed sizing of Subalgorithm 2 (variant="literal").
    alpha = CAR.cases["ch2-fig2.5"].params["alpha"]
    ctrl = controllers.make("fwd_car", "guiding", alpha=alpha, N=N, max_cycles=1,
                            variant="literal")
    traj = run(CAR, ctrl, x0, t_final=1000.0)
    assert traj.status == "controller_failure"  # stopped at the entry of cycle 2
    assert len(ctrl.history) == 2
    V_after = ctrl.history[1].V
    assert V_after == pytest.approx(spec_V, rel=0.05)
    # One cycle = Subalgorithm 1, e2b (N reps), e2c, e2d (N reps), Subalgorithm 1.
    seq = phase_sequence(traj)
    assert seq.count("2c") == 1 and seq.count("2b.ii") == N and seq.count("2d.ii") == N


def test_car_original_thesis_claim_V_below_1e3_after_one_cycle_with_defaults():
    ctrl = controllers.make("fwd_car", "guiding", max_cycles=1)  # alpha = 10, N = 30
    traj = run(CAR, ctrl, CAR_SPEC_START, t_final=1000.0)
    assert ctrl.history[0].V == 0.5 and ctrl.history[1].V < 1e-3
    # e2b reaches theta = pi/2 (|y_p| = 1 > pi/6) and e2c removes y there.
    k = traj.phase.index("2c")
    assert traj.x[k, 3] == pytest.approx(math.pi / 2, abs=1e-9)
    assert traj.x[traj.phase.index("2d.i"), 2] == pytest.approx(0.0, abs=1e-9)
    # From |y_p| >= pi/4 the homogeneous sizing is the printed one, (pi/4, pi/2).
    assert ctrl.sizing(1.0) == (math.pi / 4, math.pi / 2)
    literal = controllers.make("fwd_car", "guiding", max_cycles=1, variant="literal")
    run(CAR, literal, CAR_SPEC_START, t_final=1000.0)
    assert literal.history[1].p == ctrl.history[1].p


def test_car_original_literal_small_y_cycles_keep_their_size_and_contract_by_a_fixed_factor():
    """The defect of the printed sizing below |y_p| = pi/(2 sqrt(alpha-1)) (docs).

    phi* = |y_p| and Theta = sqrt(alpha - 1)|y_p| make every arc (ii) sqrt(alpha - 1)/N long
    whatever |y_p| is, so x swings by that much in every cycle, a cycle always takes 8N + 2
    switches, and the 2N sideways offsets ((alpha - 1)|y_p|/(2 N^2) each) remove only the
    fraction (alpha - 1)/N of y_p: V(p) shrinks by (1 - (alpha - 1)/N)^2 per cycle, 0.3025
    for alpha = 10, N = 20.
    """
    N, alpha = 20, 10.0
    ctrl = controllers.make("fwd_car", "guiding", N=N, max_cycles=6, variant="literal")
    traj = run(CAR, ctrl, CAR_SPEC_START, t_final=2000.0)
    V = np.array([h.V for h in ctrl.history])
    ratios = V[2:] / V[1:-1]
    np.testing.assert_allclose(ratios, (1 - (alpha - 1) / N) ** 2, rtol=0.06)
    arc = math.sqrt(alpha - 1) / N
    for mask, n_switches, h in list(zip(cycle_masks(ctrl, traj), switches_per_cycle(ctrl, traj),
                                        ctrl.history))[1:-1]:
        assert abs(h.p[2]) < 0.05
        assert np.max(np.abs(traj.x[mask, 1])) == pytest.approx(arc, rel=0.05)
        assert n_switches == 8 * N + 2


@pytest.mark.parametrize("y_p", [1e-2, 1e-3, 1e-4, -1e-3])
def test_car_original_homogeneous_cycle_shrinks_with_y_p_and_leaves_a_higher_order_residual(y_p):
    """The default sizing phi* = |y_p|^(1/3), Theta = sqrt(N |y_p| tan phi*) (docs).

    phi swings to phi*, theta to Theta, x by one arc Theta/(N tan phi*) ~ |y_p|^(1/3)/sqrt(N);
    the 2N offsets remove y_p to leading order, the rest is below Theta^2 |y_p|.
    """
    ctrl = controllers.make("fwd_car", "guiding", max_cycles=1)
    traj = run(CAR, ctrl, (0.0, 0.0, y_p, 0.0), t_final=1000.0, tol=0.0)
    assert traj.status == "controller_failure" and len(ctrl.history) == 2
    N = ctrl.N
    phi_star, Theta = ctrl.sizing(y_p)
    assert phi_star == pytest.approx(abs(y_p) ** (1 / 3), rel=1e-12) and Theta < math.pi / 2
    arc = Theta / (N * math.tan(phi_star))
    assert arc == pytest.approx(abs(y_p) ** (1 / 3) / math.sqrt(N), rel=0.02)  # tan phi* ~ phi*
    X = traj.x[cycle_masks(ctrl, traj)[0]]
    assert np.max(np.abs(X[:, 0])) == pytest.approx(phi_star, rel=1e-9)
    assert np.max(np.abs(X[:, 3])) == pytest.approx(Theta, rel=1e-9)
    assert np.max(np.abs(X[:, 1])) == pytest.approx(arc, rel=0.02)
    assert abs(ctrl.history[1].p[2]) <= Theta ** 2 * abs(y_p)
    assert switches_per_cycle(ctrl, traj)[0] <= 8 * N + 2
    # The printed sizing from the same start swings x by sqrt(alpha - 1)/N = 0.1 instead.
    literal = controllers.make("fwd_car", "guiding", max_cycles=1, variant="literal")
    traj = run(CAR, literal, (0.0, 0.0, y_p, 0.0), t_final=1000.0, tol=0.0)
    X = traj.x[cycle_masks(literal, traj)[0]]
    assert np.max(np.abs(X[:, 1])) == pytest.approx(math.sqrt(literal.alpha - 1) / N, rel=0.02)
    assert abs(literal.history[1].p[2]) > 0.6 * abs(y_p)


def test_car_original_literal_handedness_moves_away_for_negative_y():
    # mirror=False: e2b always raises theta with phi* > 0; its drift is always to the car's
    # right, which for y_p < 0 pushes y further from 0: V grows in the second cycle.
    ctrl = controllers.make("fwd_car", "guiding", N=20, mirror=False, max_cycles=2)
    run(CAR, ctrl, CAR_SPEC_START, t_final=2000.0)
    V = [h.V for h in ctrl.history]
    assert ctrl.history[1].p[2] < 0
    assert V[1] == pytest.approx(8.3e-4, rel=0.05) and V[2] > 2 * V[1]


def test_car_original_literal_with_N_alpha_minus_1_parks_exactly_in_few_cycles():
    # With N = alpha - 1 the printed sizing's offsets remove y_p to leading order too.
    ctrl = controllers.make("fwd_car", "guiding", N=9, variant="literal")
    traj = run(CAR, ctrl, CAR_SPEC_START, t_final=1000.0)
    assert traj.status == "converged" and np.linalg.norm(traj.x_final) <= 1e-9
    assert len(ctrl.history) <= 4


@pytest.mark.slow
def test_car_original_repeated_cycles_reach_1e8_with_defaults():
    ctrl = controllers.make("fwd_car", "guiding", eps=1e-8)  # alpha = 10, N = 30
    traj = run(CAR, ctrl, CAR_SPEC_START, t_final=5000.0)
    assert traj.phase[-1] == "done"
    V_final = 0.5 * float(np.dot(traj.x_final, traj.x_final))
    assert V_final <= 1e-8
    V = [h.V for h in ctrl.history]
    assert all(b < a for a, b in zip(V, V[1:]))  # monotone entry values
    assert len(ctrl.history) <= 4  # V(p) = 0.5, 3.6e-4, 6.2e-6, 5.6e-10


def test_car_original_eps_lies_above_what_subalgorithm_1_leaves_of_x():
    """Once |x| <= switch_tol Subalgorithm 1 skips its x-step and no Step-2 cycle moves x, so a
    T point may keep |x| up to switch_tol and V(p) ~ x^2/2 stays there. From this start the
    generic eps = 1e-22 is below that: the cycles repeat on a point with x ~ 4e-11, y ~ 0, on
    ever shorter motions, until the simulator stops the run as chattering. The car's
    eps = 1e-20 (>= switch_tol^2 / 2) ends the same run as done."""
    x0 = (1.077, -0.363, 0.153, -0.292)
    ctrl = controllers.make("fwd_car", "guiding")
    assert ctrl.practical.eps == 1e-20 >= ctrl.practical.switch_tol ** 2 / 2
    traj = run(CAR, ctrl, x0, t_final=3000.0, tol=0.0)
    assert traj.phase[-1] == "done" and ctrl.V(traj.x_final) <= ctrl.practical.eps
    assert_no_chattering(traj)
    generic = controllers.make("fwd_car", "guiding", eps=1e-22)
    traj = run(CAR, generic, x0, t_final=3000.0, tol=0.0)
    assert traj.status == "chattering", traj.reason
    p = generic.history[-1].p
    assert 0.0 < abs(p[1]) <= generic.practical.switch_tol and abs(p[2]) < 1e-15


def test_car_original_scaled_by_V_as_in_the_thesis_gives_the_same_cycle():
    plain = controllers.make("fwd_car", "guiding", N=5, max_cycles=1)
    run(CAR, plain, CAR_SPEC_START, t_final=1000.0)
    scaled = controllers.make("fwd_car", "guiding", N=5, max_cycles=1, speed_scaling="V",
                              scale_period=0.5)
    traj = run(CAR, scaled, CAR_SPEC_START, t_final=5000.0)
    np.testing.assert_allclose(scaled.history[1].p, plain.history[1].p, atol=1e-8)
    assert scaled.history[1].t > plain.history[1].t
    assert traj.status == "controller_failure"


@pytest.mark.slow
def test_car_original_random_starts_converge_with_bounded_switching():
    """50 seeded starts over CAR_START_REGION with the defaults (alpha = 10, N = 30).

    Every run reaches ||x|| <= 1e-6 within 5 cycles; each cycle makes at most 8N + 6 guard
    switches (e2b and e2d 4N each, e2c, one pass of Subalgorithm 1) and never chatters;
    every cycle shrinks V(p) at least 5 times (the closed form of the cycle gives
    |y_p| -> at most 0.41 |y_p|); from |y_p| >= pi/4 (the printed cycle) V < 1e-3 after one
    cycle, the thesis' claim.
    """
    N = 30
    for x0 in car_random_starts(50, seed=17):
        ctrl = controllers.make("fwd_car", "guiding")
        traj = run(CAR, ctrl, x0, t_final=1000.0, tol=1e-6)
        assert_no_chattering(traj)
        assert traj.status == "converged", (x0, traj.reason)
        assert 1 <= len(ctrl.history) <= 5, x0
        assert max(switches_per_cycle(ctrl, traj)) <= 8 * N + 6, x0
        V = [h.V for h in ctrl.history]
        assert all(b <= 0.2 * a for a, b in zip(V, V[1:])), (x0, V)
        if abs(ctrl.history[0].p[2]) >= math.pi / 4:
            assert V[1] < 1e-3, (x0, V)


@pytest.mark.slow
def test_car_original_literal_random_starts_park_exactly_with_N_alpha_minus_1():
    failures = []
    for x0 in car_random_starts(20, seed=7):
        ctrl = controllers.make("fwd_car", "guiding", N=9, variant="literal")
        traj = run(CAR, ctrl, x0, t_final=2000.0)
        assert_no_chattering(traj)
        if traj.status != "converged" or np.linalg.norm(traj.x_final) > 1e-9:
            failures.append((x0, traj.status, traj.reason))
        assert len(ctrl.history) <= 6
    assert not failures


# ----------------------------------------------------------------------------------------
# Car: simplified parallel parking (thesis §2.6.2)
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("phi_lim", [math.pi / 4, None], ids=["capped", "uncapped"])
@pytest.mark.parametrize("x0", PARALLEL_STARTS)
def test_parallel_parking_is_exact_from_the_spec_starts(x0, phi_lim):
    ctrl = controllers.make("fwd_car", "guiding-parallel", phi_lim=phi_lim)
    traj = run(CAR, ctrl, x0, t_final=100.0)
    assert traj.status == "converged"
    assert np.linalg.norm(traj.x_final) <= 1e-9
    assert 0.5 * float(np.dot(traj.x_final, traj.x_final)) <= 1e-24  # the thesis: below 1e-27
    assert len(ctrl.history) == 1  # one manoeuvre
    seq = phase_sequence(traj)
    assert seq[-5:] == ["2", "3", "4", "5", "6"]
    if phi_lim is not None:
        manoeuvre = [i for i, p in enumerate(traj.phase) if p in ("2", "3", "4", "5", "6")]
        assert np.max(np.abs(traj.x[manoeuvre, 0])) <= phi_lim + 1e-12


@pytest.mark.parametrize("y_p", [2.0, 1.0, 0.5, 0.1, 0.02, -0.5])
def test_parallel_parking_theta_and_y_vanish_together(y_p):
    ctrl = controllers.make("fwd_car", "guiding-parallel")
    traj = run(CAR, ctrl, (0.0, 0.0, y_p, 0.0), t_final=100.0)
    assert traj.status == "converged" and np.linalg.norm(traj.x_final) <= 1e-9
    k = traj.phase.index("5")  # end of Step 4: theta = 0 and, by (2.92), y = 0 too
    assert abs(traj.x[k, 3]) <= 1e-10 and abs(traj.x[k, 2]) <= 1e-9
    if y_p == 0.02:
        # alpha V(p) makes the manoeuvre near the goal long and shallow (~4.4 in x).
        assert 4.2 < np.ptp(traj.x[:, 1]) < 4.6


def test_parallel_parking_random_starts_are_exact():
    for x0 in car_random_starts(25, seed=7):
        ctrl = controllers.make("fwd_car", "guiding-parallel")
        traj = run(CAR, ctrl, x0, t_final=200.0)
        assert_no_chattering(traj)
        assert traj.status == "converged", (x0, traj.reason)
        assert np.linalg.norm(traj.x_final) <= 1e-9
        assert len(ctrl.history) == 1


def test_parallel_parking_in_a_sampled_loop_practically_stabilises():
    # Physics-like use (called every 1 ms, guards ignored): tolerances at the sampling level.
    ctrl = controllers.make("fwd_car", "guiding-parallel", impasse_tol=1e-2, eps=1e-4,
                            disturbance_tol=1e-2)
    x, phases = sampled_loop(ctrl, CAR, PARALLEL_STARTS[3], 1e-3, 60.0)
    assert phases[-1][1] == "done" and np.linalg.norm(x) <= math.sqrt(2 * 2e-4)
    assert ctrl.cycle == 1 and ctrl.restarts == 0


def test_parallel_parking_input_bounds_retime_only():
    x0 = PARALLEL_STARTS[1]
    free = run(CAR, controllers.make("fwd_car", "guiding-parallel"), x0, 100.0)
    bounded = run(CAR, controllers.make("fwd_car", "guiding-parallel", input_bounds=(0.3, 0.5)),
                  x0, 400.0)
    assert bounded.status == "converged"
    np.testing.assert_allclose(switch_states(bounded)[1], switch_states(free)[1], atol=1e-9)
    assert bounded.t_final > 2 * free.t_final


# ----------------------------------------------------------------------------------------
# Registry
# ----------------------------------------------------------------------------------------


def test_registry_entries_and_parameter_errors():
    names = {(e.system, e.name) for e in controllers.pairs()}
    assert {("unicycle", "guiding"), ("fwd_car", "guiding"),
            ("fwd_car", "guiding-parallel")} <= names
    assert isinstance(controllers.make("fwd_car", "guiding"), CarOriginalStrategy)
    assert isinstance(controllers.make("fwd_car", "guiding-parallel"), CarParallelParking)
    with pytest.raises(ValueError, match="valid"):
        controllers.make("fwd_car", "guiding", steps=3)
    with pytest.raises(ValueError, match="fwd_car"):
        CarParallelParking(UNICYCLE)
    with pytest.raises(ValueError, match="N"):
        CarOriginalStrategy(CAR, N=0)
    with pytest.raises(ValueError, match="valid: homogeneous, literal"):
        CarOriginalStrategy(CAR, variant="printed")
    with pytest.raises(ValueError, match="phi_lim"):
        CarParallelParking(CAR, phi_lim=2.0)


# ----------------------------------------------------------------------------------------
# Parallel parking on a sampled vehicle (the physics model's defects, docs/guiding/chapter2.md)
# ----------------------------------------------------------------------------------------


def sampled_parallel(cls=CarParallelParking, **overrides) -> CarParallelParking:
    """The parallel-parking strategy with the registry's sampled-loop (MuJoCo) parameters."""
    params = {**controllers.spec("fwd_car", "guiding-parallel").parameters("mujoco"), **overrides}
    practical, own = split_practicalities(params)
    return cls(CAR, practical=practical, **own)


class _OpenLoopArc(CarParallelParking):
    """Step 4 as the open-loop arc of (2.92): the steering is not servoed to (2.94)."""

    ARC_GAIN = 0.0


def lagged_car_loop(ctrl, x0, t_final=60.0, dt=0.01, lag=0.07, curvature_gain=1.0):
    """A vehicle-like sampled loop: the controller is called every ``dt`` (guards ignored);
    the speed follows the command through a first-order lag ``lag`` (at 0.3 m/s the car
    coasts ~2 cm after a stop, as the MuJoCo car does) and the realised curvature is
    ``curvature_gain tan(phi)`` (a wheel-radius / slip error). Euler at dt/10."""
    x = np.asarray(x0, float).copy()
    speed, t, h = 0.0, 0.0, dt / 10
    ctrl.reset(x.copy())
    log = []
    while t < t_final:
        cmd = ctrl(t, x.copy())
        log.append((t, cmd.phase, x.copy()))
        if cmd.phase == "done":
            break
        u = cmd.input(t)
        for _ in range(10):
            speed += h * (u[1] - speed) / lag
            phi, th = x[0], x[3]
            x = x + h * np.array([u[0], math.cos(th) * speed, math.sin(th) * speed,
                                  curvature_gain * math.tan(phi) * speed])
        t += dt
    return x, log


def _phase_runs(log) -> list[str]:
    runs = []
    for _, phase, _ in log:
        if not runs or runs[-1] != phase:
            runs.append(phase)
    return runs


def _state_entering(log, phase: str) -> np.ndarray:
    return next(x for _, p, x in log if p == phase)


def test_sampled_subalgorithm_1_without_approach_overshoots_theta_every_pass():
    # Defect: 1c drives until theta = 0 at phi = pi/4 and the car coasts ~2 cm past the
    # surface, i.e. ~0.02 rad of theta, four times the impasse tolerance: every pass of
    # Subalgorithm 1 ends outside T and the next one overshoots again (never parks).
    # (The measurement filter off too: predicting the commanded stop, it also hides part of
    # the coasting from Step 1.)
    x0 = (0.0, 0.03, 0.5, 0.03)
    x, log = lagged_car_loop(sampled_parallel(approach_time=None, filter_tau=None), x0)
    runs = _phase_runs(log)
    assert runs.count("1b") >= 5 and "2" not in runs and log[-1][1] != "done"
    # Fix: the approach retiming (same path) reaches each surface at a tenth of the speed;
    # one pass lands in T and one manoeuvre parks within 1 cm / 0.2 deg.
    ctrl = sampled_parallel()
    x, log = lagged_car_loop(ctrl, x0)
    runs = _phase_runs(log)
    assert runs.count("1b") == 1 and runs[-6:] == ["2", "3", "4", "5", "6", "done"]
    assert len(ctrl.history) == 1 and ctrl.restarts == 0
    assert np.max(np.abs(x[1:3])) <= 0.01 and np.max(np.abs(x[[0, 3]])) <= math.radians(0.2)


def test_sampled_parallel_parking_coasting_car_parks_in_one_manoeuvre():
    ctrl = sampled_parallel()
    x, log = lagged_car_loop(ctrl, (0.0, 0.0, 0.5, 0.0), lag=0.1)
    assert _phase_runs(log) == ["2", "3", "4", "5", "6", "done"]
    assert len(ctrl.history) == 1 and ctrl.restarts == 0
    assert abs(_state_entering(log, "5")[2]) <= 0.005  # theta and y vanish together (2.92)
    assert np.max(np.abs(x[1:3])) <= 0.01


@pytest.mark.parametrize("gain", [0.97, 1.03])
def test_sampled_arc_feedback_absorbs_a_curvature_error(gain):
    # Defect: with a realised curvature 3 % off, the open-loop arc reaches theta = 0 with
    # y left at 2-7 cm (then a second manoeuvre is needed). Fix: Step 4 servoes the steering
    # to (2.94) at the measured state; y is left at millimetres and one
    # manoeuvre parks.
    open_ctrl = sampled_parallel(_OpenLoopArc)
    _, open_log = lagged_car_loop(open_ctrl, (0.0, 0.0, 0.5, 0.0), curvature_gain=gain)
    assert abs(_state_entering(open_log, "5")[2]) >= 0.015
    ctrl = sampled_parallel()
    x, log = lagged_car_loop(ctrl, (0.0, 0.0, 0.5, 0.0), curvature_gain=gain)
    assert abs(_state_entering(log, "5")[2]) <= 0.0075
    assert len(ctrl.history) == 1 and log[-1][1] == "done"
    assert np.max(np.abs(x[1:3])) <= 0.01 and np.max(np.abs(x[[0, 3]])) <= math.radians(0.5)


def test_sampled_parallel_parking_from_a_centimetre_offset_makes_a_manoeuvre():
    # Defect: at y = 1.04 cm (V = 5.4e-5, just above eps) the Step-2 guard in absolute form,
    # tan(phi_star)|y| - (1 - cos theta) ~ alpha V |y|, is already below switch_tol: Step 2
    # and every later step were skipped, so each cycle made no motion and the 50-cycle bound
    # was spent at once ("bound of 50 cycles exhausted with V = 5.4e-05" from y = 0.1 m).
    ctrl = sampled_parallel()
    x0 = np.array([0.0, 0.0, 0.0104, 0.0])
    p = ctrl.practical
    phi_star = max(min(ctrl.alpha * ctrl.V(x0), 0.5 * ctrl.phi_lim), 10 * p.switch_tol)
    assert ctrl.V(x0) > p.eps and math.tan(phi_star) * x0[2] < p.switch_tol
    ctrl.reset(x0)
    assert ctrl(0.0, x0).phase == "2"   # the relative guard still has a surface to reach
    x, log = lagged_car_loop(sampled_parallel(), x0)
    assert _phase_runs(log) == ["2", "3", "4", "5", "6", "done"]
    assert np.max(np.abs(x[1:3])) <= 0.01


def test_parallel_parking_steering_steps_do_not_restart_on_stopping_drift():
    # 1b (steer to pi/4) from a state in which 1a has nothing to do; the car then rolls on
    # by more than disturbance_tol (its stopping distance after the drive before): the
    # steering continues (drift counted), where the unicycle's steps still restart Step 1.
    x = np.array([0.0, -0.5 * math.tan(0.1), 0.5, 0.1])
    ctrl = sampled_parallel()
    ctrl.reset(x)
    first = ctrl(0.0, x)
    assert first.phase == "1b" and first.u[0] > 0 and first.u[1] == 0
    drifted = x + np.array([0.1, 0.0, 0.0, 0.05])
    again = ctrl(0.3, drifted)
    assert again.phase == "1b" and again.u[0] > 0
    assert ctrl.drifts == 1 and ctrl.restarts == 0


class _NoisyMeasurement:
    """The strategy sees the state with the `noise` family's white noise at moderate strength
    (2.5 mm per position, 0.25 deg per angle, every call)."""

    SIGMA = np.array([math.radians(0.25), 0.0025, 0.0025, math.radians(0.25)])

    def __init__(self, inner, seed: int) -> None:
        self.inner, self.rng = inner, np.random.default_rng(seed)

    def reset(self, x0, t0=0.0):
        self.inner.reset(x0, t0)

    def __call__(self, t, x):
        return self.inner(t, x + self.SIGMA * self.rng.standard_normal(4))


def test_sampled_parallel_parking_filters_the_measured_heading():
    # Defect: Step 1 tests the heading against switch_tol (2e-3) and impasse_tol (5e-3), and
    # a heading read with 4.4e-3 rad of white noise sends it into the pi/4 heading correction
    # (1b-1d) for an error that is noise; Step 6 ends on a noisy x. Fix: the measurement
    # filter (filter_tau, a physics default) leaves 0.16 of the noise; no start needs the
    # correction and every run parks within 5 mm.
    spec = controllers.spec("fwd_car", "guiding-parallel")
    assert spec.parameters("mujoco")["filter_tau"] == 0.2
    assert spec.parameters("kinematic")["filter_tau"] is None  # the ideal model: x is known
    runs = {}
    for tau in (None, 0.2):
        runs[tau] = []
        for seed in range(10):
            ctrl = _NoisyMeasurement(sampled_parallel(filter_tau=tau), seed)
            x, log = lagged_car_loop(ctrl, (0.0, 0.0, 0.5, 0.0), t_final=60.0)
            runs[tau].append((_phase_runs(log).count("1b"), log[-1][1],
                              float(np.max(np.abs(x[1:3])))))
    assert sum(n for n, _, _ in runs[None]) >= 1
    assert max(e for _, _, e in runs[None]) > 0.005
    assert all(n == 0 and phase == "done" and e <= 0.005 for n, phase, e in runs[0.2])
