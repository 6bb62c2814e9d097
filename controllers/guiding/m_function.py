"""The §3.7 strategy with m guiding functions (thesis §3.7).

Every guiding function ``V_i = |lambda_i - lambda_i(0)|^2 / 2`` is paired with one
*direction*: a real input field ``g_i`` (unit piecewise-constant controls) or a virtual
direction along a bracket (realised on the real inputs by :mod:`motions`, whole periods at a
time, docs/thesis/guiding_functions.md#realising-a-virtual-motion). The state machine, decided
from the measured state at every call:

* **e1** (phase ``"1"``): sweep the functions in a fixed order; the first with
  ``|L_{d_i} V_i| > tol`` is moved with ``-sign(L_{d_i} V_i)`` until ``L_{d_i} V_i = 0``
  (one direction at a time, the sweep repeated until all vanish: thesis §3.7 Step e1);
* at the impasse point ``p``: stop if ``V(p) <= eps``; otherwise choose a *pair* ``(k, j)``
  (the direction ``d_k`` moved in 2b, the function ``V_j`` whose bracket coordinate ``mu``
  it unlocks): by default the one maximising ``|L_[d_k, d_j] V_j(p)|`` (correction G18, one
  index per cycle), or the first in a priority list;
* **2b**: move ``d_k`` with ``+1`` until the bracket test ``L_[d_k, d_j] V_j`` (or a per-pair
  override, e.g. the hopping robot's ``L_[g2,[g1,g2]] V1``, correction G19) vanishes, or
  ``V_k >= alpha V(p)``, or the excursion limit of the direction is reached;
* **2c**: dead-beat variant (default): move ``d_j`` with ``-sign(mu L_{d_j} mu)`` until
  ``mu = 0``; literal (``variant="literal"``): ``-sign(L_{d_j} V_j)`` until ``L_{d_j} V_j = 0``;
* **2d**: bring ``lambda_k`` back to its value at ``p``; then e1 again (as in
  correction G2: going through e1 covers a state pushed off the impasse set).

Practicalities (what a real vehicle needs around the algorithm): ``bounds`` scale every input
vector into the bounds (never clip), ``speed_scaling`` multiplies unit controls by ``min(1, V)``
(Remark 2.3: re-timing only), ``tol`` is the impasse-set tolerance (Remark 2.4), ``eps`` the
termination level, ``max_cycles`` bounds the Step-2 cycles (then :class:`ControllerFailure`).

The registry entries (``m_function_examples.ENTRIES``): ``guiding`` for six_state, ten_state,
hopping_robot, wmr_2_1, wmr_1_2, wmr_1_1 and ``guiding-extended`` for fire_truck (thesis
§3.7.4); ``guiding-literal`` for the systems where the dead-beat 2c is the default. An
example's data are the classes of ``m_function_data``; the strategy evaluates them through the
functions ``m_function_numerics`` compiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import sympy as sp

# The data classes are re-exported: an example's data is declared with them from here.
from controllers.guiding.m_function_data import Direction, GuidingFunction, MFunctionData, Pair
from controllers.guiding.m_function_numerics import compile_numerics
from controllers.guiding.measurement_filter import ModelFilter
from controllers.guiding.primitives import InputBounds, sign
from envs.control import Command, ControllerFailure
from envs.drift_free import DriftFreeSystem

__all__ = [
    "Direction",
    "GuidingFunction",
    "Pair",
    "MFunctionData",
    "MFunctionStrategy",
    "VARIANTS",
]

VARIANTS = ("dead-beat", "literal")


@dataclass
class _Cycle:
    pair: int
    p: list[float]
    Vp: float
    lam_k_p: float
    stage: str  # "2b", "2c", "2d"
    guard_signs: dict[str, float] = field(default_factory=dict)
    virtual_target: float | None = None
    mu_target: float = 0.0
    direction_sign: float = 1.0
    start_2d: tuple[float, float] | None = None
    guards_2b: dict[str, Callable] | None = None  # built once: they depend on p alone


class MFunctionStrategy:
    """Feedback of the §3.7 m-function strategy (thesis §3.7) over the measured state.

    Args:
        system: the real system (true fields are used for every Lie derivative, correction G17).
        data: functions, directions and pairs of the example.
        alpha: the Step-2b bound ``V_k <= alpha V(p)`` (> 1).
        variant: ``"dead-beat"`` (2c until ``mu = 0``) or ``"literal"`` (2c until
            ``L_{d_j} V_j = 0``).
        bracket_exit: whether the bracket test can end 2b (``False``: only alpha / limits).
        tol: impasse-set tolerance on the Lie derivatives and on ``mu`` (Remark 2.4); must
            not be below the simulator's guard tolerance (1e-10).
        eps: termination level ``V <= eps`` (phase ``"done"``, zero input).
        max_cycles: bound on Step-2 cycles; exceeded -> :class:`ControllerFailure`.
        bounds: input bounds (scalar or one per input); inputs are scaled, never clipped.
        speed_scaling: multiply unit controls by ``min(1, V)`` (Remark 2.3).
        filter_tau: ``None`` or 0 (the ideal model: the state is known), or the time constant [s]
            of a :class:`~controllers.guiding.measurement_filter.ModelFilter` through which
            every measured state passes before the strategy decides on it (a sampled loop
            with a noisy sensor: the switching functions and the judgement of a bracket
            period read the estimate, not the raw sample).
        progress_margin: a bracket period counts as moving its quantity the wrong way only
            if the error grew by more than this (``BracketMotion.progress_margin``); 0 on
            the ideal model.
        bracket_reach: ``None`` (the thesis' e1), or a distance: while ``|data.reach|`` is
            beyond it, e1 sweeps the real directions before the virtual ones (the drive
            brings the state to where ``lambda_A`` are privileged coordinates before a bracket
            motion is judged on them). A sampled vehicle's steering error ``delta`` reads as
            ``reach * delta`` in the trailer's ``x4 - x1 x3``, so far from ``x1 = 0`` the
            periods cannot bring it within ``tol``; with the steering at zero the drive leaves
            ``lambda_A`` unchanged to second order.
    """

    def __init__(self, system: DriftFreeSystem, data: MFunctionData, alpha: float = 10.0,
                 variant: str = "dead-beat", bracket_exit: bool = True, tol: float = 1e-9,
                 eps: float = 1e-22, max_cycles: int = 200,
                 bounds: Sequence[float] | float | None = None,
                 speed_scaling: bool = False, filter_tau: float | None = None,
                 progress_margin: float = 0.0, bracket_reach: float | None = None) -> None:
        if data.system != system.name:
            raise ValueError(f"data for {data.system!r} given to system {system.name!r}")
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}; valid: {', '.join(VARIANTS)}")
        if not alpha > 1.0:
            raise ValueError(f"alpha must be > 1, got {alpha!r}")
        if not tol > 0 or not eps >= 0:
            raise ValueError(f"need tol > 0 and eps >= 0, got tol={tol!r}, eps={eps!r}")
        if int(max_cycles) != max_cycles or max_cycles < 1:
            raise ValueError(f"max_cycles must be a positive integer, got {max_cycles!r}")
        if data.step1 not in ("sequential", "simultaneous"):
            raise ValueError(f"step1 must be 'sequential' or 'simultaneous', got {data.step1!r}")
        if data.selection not in ("max", "priority"):
            raise ValueError(f"selection must be 'max' or 'priority', got {data.selection!r}")
        self.system, self.data = system, data
        self.alpha, self.variant, self.bracket_exit = float(alpha), variant, bool(bracket_exit)
        self.tol, self.eps, self.max_cycles = float(tol), float(eps), int(max_cycles)
        self.bounds = InputBounds.of(bounds, system.m)
        self.speed_scaling = bool(speed_scaling)
        if not (progress_margin >= 0 and math.isfinite(progress_margin)):
            raise ValueError(f"progress_margin must be >= 0 and finite, got {progress_margin!r}")
        self._filter = None if not filter_tau else ModelFilter(system, float(filter_tau))
        self._c = compile_numerics(system, data, self.bounds, float(progress_margin))
        self.bracket_reach, self._reach = self._reach_of(data, bracket_reach)
        real = [i for i in data.order if data.directions[data.functions[i].direction].input
                is not None]
        self._real_first = (*real, *(i for i in data.order if i not in real))
        self._names = tuple(f.name for f in data.functions)
        self._units: dict[tuple[int, float], np.ndarray] = {}
        self.reset(np.zeros(system.n))

    def _reach_of(self, data: MFunctionData, bracket_reach: float | None
                  ) -> tuple[float | None, Callable[[Sequence[float]], float] | None]:
        """The bound and the compiled reach coordinate of ``bracket_reach`` (validated)."""
        if bracket_reach is None:
            return None, None
        if not (bracket_reach > 0 and math.isfinite(bracket_reach)):
            raise ValueError(f"bracket_reach must be None or positive and finite, got "
                             f"{bracket_reach!r}")
        if data.reach is None:
            raise ValueError(f"bracket_reach needs the data's reach coordinate; {data.system} "
                             f"declares none")
        f = sp.lambdify(self.system.symbols, data.reach, modules="math")
        return float(bracket_reach), lambda x: float(f(*x))

    # -- bookkeeping -----------------------------------------------------------------------
    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        self.cycles = 0
        self._cycle: _Cycle | None = None
        self._active: tuple[int, str] | None = None  # (direction, phase) of a virtual period
        self._rho: dict[int, float] = {}  # measured dmu/dlambda_k of each virtual pair's 2d
        self._owner: dict[int, tuple] = {}  # what each virtual motion is currently doing
        self._latch: dict[int, float] | None = None  # simultaneous e1: sign of each input
        self._memo: tuple[list[float] | None, dict[str, float]] = (None, {})
        for m in self._c.motions.values():
            m.reset()
        if self._filter is not None:
            self._filter.reset(x0, t0)

    def values(self, x: np.ndarray | Sequence[float]) -> dict[str, float]:
        """The guiding-function values ``V``, ``V1``… at ``x`` (diagnostics)."""
        return dict(self._values(x.tolist() if isinstance(x, np.ndarray) else list(x)))

    def _values(self, x: list[float]) -> dict[str, float]:
        """:meth:`values` at the state of this call (``x`` is one list per call: the values
        are computed once for it)."""
        if self._memo[0] is not x:
            vals = dict(zip(self._names, self._c.V_all(x)))
            vals["V"] = float(sum(vals.values()))
            self._memo = (x, vals)
        return self._memo[1]

    def _diag(self, x: list[float]) -> dict[str, float]:
        memo = self._memo
        d = dict(memo[1] if memo[0] is x else self._values(x))
        d["cycle"] = float(self.cycles)
        return d

    # -- primitive commands ----------------------------------------------------------------
    def _unit(self, direction: int, s: float, guards: list, phase: str,
              x: list[float]) -> Command:
        # a unit input (s = +-1; not a signed zero, which a key would not tell from +0) is
        # the same bounded vector at every call: one read-only array the commands share
        keep = not self.speed_scaling and (s == 1.0 or s == -1.0)
        u = self._units.get((direction, s)) if keep else None
        if u is None:
            d = self.data.directions[direction]
            u = np.zeros(self.system.m)
            u[d.input] = s
            if self.speed_scaling:
                u *= min(1.0, self._values(x)["V"])
            if self.bounds is not None:
                u, _ = self.bounds.scale(u)
            if keep:
                u.flags.writeable = False
                self._units[(direction, s)] = u
        return Command(u=u, phase=phase, diagnostics=self._diag(x), guards=tuple(guards))

    def _virtual_step(self, t: float, x: list[float], direction: int,
                      quantity: Callable[[np.ndarray], float], target: float,
                      phase: str) -> Command | None:
        """One call of the virtual-motion protocol for a virtual direction at a period boundary
        (docs/thesis/guiding_functions.md#realising-a-virtual-motion).

        The first-order coordinates listed in ``data.cleanup`` are re-zeroed (real inputs)
        before the next period (item 4 of that protocol); ``None`` when the quantity is on target.
        """
        for i in self.data.cleanup:
            f = self.data.functions[i]
            c = self._c.LV[i](x)
            if abs(c) > self.tol and self.data.directions[f.direction].input is not None:
                return self._unit(f.direction, -sign(c), [self._c.LV[i]], phase + "-clean", x)
        for other in [d for d in self._owner if d != direction]:
            # Another bracket motion runs now: the one it interrupted (an e1 sweep that left
            # it for a later function) is a new motion when it resumes. Its last period's error
            # predates this motion's periods, so judging its next period against it would
            # charge this motion's side effects, and the sensor's noise, to that one and halve
            # its amplitude for them, the halvings adding up over the whole sweep.
            self._c.motions[other].reset()
            del self._owner[other]
        motion = self._c.motions[direction]
        purpose = (phase, self.cycles, target)
        if self._owner.get(direction) != purpose:
            # a new motion: no halvings or period book-keeping carried over from another one
            motion.reset()
            self._owner[direction] = purpose
        cmd = motion.step(t, np.array(x), quantity, target, self.tol, phase, self._diag(x))
        self._active = None if cmd is None else (direction, phase)
        return cmd

    # -- the state machine -----------------------------------------------------------------
    def __call__(self, t: float, x: np.ndarray) -> Command:
        # The strategy reads the state as plain floats (one list per call): the compiled
        # functions are scalar ``math`` code, on which numpy's scalars are slower.
        if self._filter is None:
            return self._command(t, np.asarray(x, dtype=float).tolist())
        cmd = self._command(t, self._filter.estimate(t, x))
        self._filter.commanded(cmd)
        return cmd

    def _command(self, t: float, x: list[float]) -> Command:
        if self._active is not None:  # a virtual period is never cut (whole periods only)
            direction, phase = self._active
            motion = self._c.motions[direction]
            if motion.runs_at(t):
                return motion.current(t, phase, self._diag(x))
        for _ in range(64):  # stage transitions within one call
            cmd = self._cycle_command(t, x) if self._cycle is not None else self._e1(t, x)
            if cmd is not None:
                return cmd
        raise ControllerFailure(f"{self.system.name}: no command after 64 stage transitions "
                                f"at t = {t:.6g}")

    def _simultaneous(self, x: list[float]) -> Command | None:
        """e1 with all real directions at once (thesis §3.7.3 Step 1, latched as in Chapter 2):
        ``u_i = -sign(L_{d_i} V_i)`` fixed at the start, each set to zero for good the first
        time its Lie derivative reaches zero; ``None`` once all are latched."""
        real = [i for i in self.data.order
                if self.data.directions[self.data.functions[i].direction].input is not None]
        if self._latch is None:
            start = {i: -sign(self._c.LV[i](x)) for i in real
                     if abs(self._c.LV[i](x)) > self.tol}
            if not start:
                return None
            self._latch = start
        for i, s in list(self._latch.items()):
            c = self._c.LV[i](x)
            if abs(c) <= self.tol or sign(c) == s:  # reached or crossed zero: latch
                del self._latch[i]
        if not self._latch:
            self._latch = None
            return self._simultaneous(x)  # sweep again if an earlier one drifted
        u = np.zeros(self.system.m)
        for i, s in self._latch.items():
            u[self.data.directions[self.data.functions[i].direction].input] = s
        if self.speed_scaling:
            u *= min(1.0, self._values(x)["V"])
        if self.bounds is not None:
            u, _ = self.bounds.scale(u)
        return Command(u=u, phase="1", diagnostics=self._diag(x),
                       guards=tuple(self._c.LV[i] for i in self._latch))

    def _e1(self, t: float, x: list[float]) -> Command | None:
        """e1: one function at a time until every ``L_{d_i} V_i`` vanishes (to within
        ``max(tol, step1_relative_tol * V)``); then Step 2."""
        if self.data.step1 == "simultaneous":
            cmd = self._simultaneous(x)
            if cmd is not None:
                return cmd
        done = self.tol
        if self.data.step1_relative_tol > 0.0:
            done = max(done, self.data.step1_relative_tol * self._values(x)["V"])
        order = self.data.order
        if self._reach is not None and abs(self._reach(x)) > self.bracket_reach:
            order = self._real_first
        for i in order:
            f = self.data.functions[i]
            c = self._c.LV[i](x)
            d = self.data.directions[f.direction]
            if d.input is not None:
                if abs(c) > done:
                    return self._unit(f.direction, -sign(c), [self._c.LV[i]], "1", x)
            else:
                lam = self._c.lam[i][0]
                if abs(lam(x)) > self.tol:
                    cmd = self._virtual_step(t, x, f.direction, lam, 0.0, "1")
                    if cmd is not None:
                        return cmd
        return self._start_cycle(t, x)

    def _start_cycle(self, t: float, x: list[float]) -> Command | None:
        V = self._values(x)["V"]
        if V <= self.eps:
            return Command(u=np.zeros(self.system.m), phase="done", diagnostics=self._diag(x))
        choice = self._choose_pair(x)
        if choice is None:
            return Command(u=np.zeros(self.system.m), phase="done", diagnostics=self._diag(x))
        if self.cycles >= self.max_cycles:
            raise ControllerFailure(
                f"{self.system.name}: {self.max_cycles} Step-2 cycles (max_cycles) without "
                f"reaching V <= {self.eps:g}; V = {V:.3g}")
        self.cycles += 1
        k = self.data.pairs[choice].moved
        lam_k = self._c.lam[k][0](x)
        self._cycle = _Cycle(choice, list(x), V, lam_k, "2b")
        sgn = self._c.pair_sign[choice]
        if sgn is not None:
            self._cycle.direction_sign = sign(sgn(x)) or 1.0
        return None

    def _choose_pair(self, x: list[float]) -> int | None:
        best, best_score = None, 0.0
        for n, p in enumerate(self.data.pairs):
            if abs(self._c.pair_mu[n](x)) <= self.tol:
                continue
            score = abs(self._c.pair_score[n](x))
            if score <= self.tol:
                continue
            if self.data.selection == "priority":
                return n
            if score > best_score:
                best, best_score = n, score
        return best

    def _cycle_command(self, t: float, x: list[float]) -> Command | None:
        cy = self._cycle
        pair = self.data.pairs[cy.pair]
        fk, fj = self.data.functions[pair.moved], self.data.functions[pair.target]
        if cy.stage == "2b":
            cmd = self._stage_2b(t, x, cy, pair, fk)
            if cmd is None:
                cy.stage = "2c"
                cy.guard_signs = {}
                if self.data.directions[fk.direction].input is None and pair.compensate:
                    # A virtual motion moves mu too, at higher order (the truck's four-segment
                    # drives move y; the trailer's (3.129) turns the trailer 1.5 times as much
                    # as it moves y). 2d will move lambda_k back by -dlam and mu by about
                    # rho * (-dlam), rho = dmu/dlam measured in this 2b, averaged with the one
                    # measured in the last 2d of this pair (the motion's ratio depends on the
                    # state), so 2c aims at mu = rho * dlam.
                    n = cy.pair
                    dlam = self._c.lam[pair.moved][0](x) - cy.lam_k_p
                    dmu = self._c.pair_mu[n](x) - self._c.pair_mu[n](cy.p)
                    rho_2b = dmu / dlam if abs(dlam) > self.tol else 0.0
                    rho = 0.5 * (rho_2b + self._rho[n]) if n in self._rho else rho_2b
                    cy.mu_target = rho * dlam
            return cmd
        if cy.stage == "2c":
            cmd = self._stage_2c(t, x, cy, pair, fj)
            if cmd is None:
                cy.stage = "2d"
                cy.start_2d = (self._c.lam[pair.moved][0](x), self._c.pair_mu[cy.pair](x))
            return cmd
        cmd = self._stage_2d(t, x, cy, pair, fk)
        if cmd is None:
            if cy.start_2d is not None and self.data.directions[fk.direction].input is None:
                dlam = self._c.lam[pair.moved][0](x) - cy.start_2d[0]
                if abs(dlam) > 1e3 * self.tol:
                    self._rho[cy.pair] = (self._c.pair_mu[cy.pair](x) - cy.start_2d[1]) / dlam
            self._cycle = None
        return cmd

    def _excursion(self, cy: _Cycle, fk: GuidingFunction) -> float:
        d = self.data.directions[fk.direction]
        pair = self.data.pairs[cy.pair]
        room = math.sqrt(2.0 * max(self.alpha * cy.Vp - self._c.V[pair.moved](cy.p), 0.0))
        if d.limit is not None:
            room = min(room, d.limit)
        if pair.gain is not None:
            room = min(room, pair.gain * abs(self._c.pair_mu[cy.pair](cy.p)))
        return room

    def _stage_2b(self, t, x, cy, pair, fk) -> Command | None:
        k = pair.moved
        d = self.data.directions[fk.direction]
        if d.input is None:  # virtual: move lambda_k to its bound with whole periods
            if cy.virtual_target is None:
                cy.virtual_target = cy.lam_k_p + cy.direction_sign * self._excursion(cy, fk)
            return self._virtual_step(t, x, fk.direction, self._c.lam[k][0],
                                      cy.virtual_target, "2b")
        guards = cy.guards_2b
        if guards is None:
            n = cy.pair
            alpha_Vp = self.alpha * cy.Vp
            lam_k, lam_k_p = self._c.lam[k][0], cy.lam_k_p
            Vk = self._c.V[k]
            # V_k = alpha V(p) written in the units of x (a square root), so that the guard
            # is not below the simulator's surface tolerance near the set point
            root = math.sqrt(2.0 * alpha_Vp)
            guards = {"alpha": lambda z: math.sqrt(2.0 * Vk(z)) - root}
            if d.limit is not None:
                lim = d.limit
                guards["limit"] = lambda z: abs(lam_k(z) - lam_k_p) - lim
            if self.bracket_exit and pair.use_test:
                guards["test"] = self._c.pair_test[n]
            cy.guards_2b = guards
        if not cy.guard_signs:
            cy.guard_signs = {name: sign(g(x)) for name, g in guards.items()}
        for name, g in guards.items():
            s0, v = cy.guard_signs[name], g(x)
            if s0 == 0 or abs(v) <= self.tol or sign(v) != s0:
                return None
        cmd = self._unit(fk.direction, cy.direction_sign, list(guards.values()), "2b", x)
        if pair.together:
            u = np.array(cmd.u, dtype=float)  # the unit input is shared: a copy of it
            for extra in pair.together:
                u[self.data.directions[self.data.functions[extra].direction].input] = u[d.input]
            if self.bounds is not None:
                u, _ = self.bounds.scale(u)
            cmd.u = u
        return cmd

    def _stage_2c(self, t, x, cy, pair, fj) -> Command | None:
        n, j = cy.pair, pair.target
        d = self.data.directions[fj.direction]
        if self.variant == "dead-beat":
            mu0, Lmu = self._c.pair_mu[n], self._c.pair_Lmu[n]
            target = cy.mu_target
            mu = (lambda z: mu0(z) - target) if target else mu0
            if d.input is None:
                return self._virtual_step(t, x, fj.direction, mu, 0.0, "2c")
            v = mu(x)
            if "mu" not in cy.guard_signs:
                cy.guard_signs["mu"] = sign(v)
            if abs(v) <= self.tol or sign(v) != cy.guard_signs["mu"]:
                return None
            rate = Lmu(x)
            if abs(rate) <= self.tol:
                raise ControllerFailure(
                    f"{self.system.name}: Step 2c cannot move mu (L mu = {rate:.3g}) after 2b "
                    f"at t = {t:.6g}; increase alpha or the direction's limit")
            return self._unit(fj.direction, -sign(v * rate), [mu], "2c", x)
        c = self._c.LV[j](x)
        if d.input is None:
            raise ControllerFailure("literal 2c along a virtual direction is not supported")
        if "LV" not in cy.guard_signs:
            cy.guard_signs["LV"] = sign(c)
        if abs(c) <= self.tol or sign(c) != cy.guard_signs["LV"]:
            return None
        return self._unit(fj.direction, -sign(c), [self._c.LV[j]], "2c", x)

    def _stage_2d(self, t, x, cy, pair, fk) -> Command | None:
        k = pair.moved
        d = self.data.directions[fk.direction]
        lam_k = self._c.lam[k][0]
        if d.input is None:
            return self._virtual_step(t, x, fk.direction, lam_k, cy.lam_k_p, "2d")
        for i in (k, *pair.together):
            c = self._c.LV[i](x)
            if abs(c) > self.tol:
                return self._unit(self.data.functions[i].direction, -sign(c), [self._c.LV[i]],
                                  "2d", x)
        return None
