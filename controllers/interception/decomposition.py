"""Trajectory interception with decompositions and sinusoidal steering (thesis §4.7,
(4.139)-(4.166); docs/thesis/trajectory_interception.md#decompositions-with-sinusoids-47).

For systems whose extension needs a bracket of degree 3 or more (WMR (1,1), the front-wheel
drive car through the same structure, the fire truck, the underwater vehicle with two failed
actuators' worth of rank, the car with one trailer), the thesis splits the Chapter-4 state
``z = (z_S1, z_S2)``: ``S1`` is a subsystem whose fields do not depend on ``z_S2`` and whose
extension needs only degree-2 brackets; ``S2`` integrates the same inputs. The strategy
repeats

* an interception step: the trajectory-interception feedback of ``S1`` (extension of the
  true ``S1`` fields, ``W = |z_S1|^2 / 2``, TIP solved on a nilpotent approximation of
  ``S1``, thesis §4.5) until ``dist(z, S1) = |z_S1| < eps``;
* a sinusoid step: open-loop sinusoids along the higher bracket that reaches ``S2`` until the
  target ``S2`` coordinate is below ``eps`` (trailer: two interception / sinusoid pairs);
* ``eps := eps / 2`` (the thesis' illegible "Step c: eps := ...", read as halving).

Sinusoid variants: ``"fixed"`` replays whole periods at the printed gains (the sign chosen to
reduce the target); a fixed displacement per period cannot bring the target below half of it,
so the eps loop stalls (shown by a test). ``"scaled"`` (ours, default) adapts the one gain the
target displacement is odd and nearly linear in: a table of the one-period displacement from
the set point over ``rho * gain``, ``rho in [-1, 1]``, is inverted every period to ask for
``-z_target`` (bounded by the printed amplitude).

The controller takes and returns the vehicle's (catalogue) ordering; the example's
:class:`~controllers.interception.decomposition_examples.Ordering` maps it to Chapter 4.
Diagnostics every period: ``V = |x|^2/2``, ``W``, ``eps``, and ``interception_error`` (the
``S1`` state reached at the end of an interception period versus the held ``S1`` extension's
prediction) in the command that follows it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.interpolate import PchipInterpolator

from controllers.interception.decomposition_examples import (
    EXAMPLES,
    SAMPLED_DEFAULTS,
    DecompositionExample,
    Ordering,
    S1Approximation,
    SinusoidPattern,
)
from controllers.interception.extension import Extension, ExtensionFeedback
from controllers.interception.feedback import InterceptionController
from controllers.interception.laws import SignedAreaLaw, ThesisHeisenbergLaw, ThesisSharedSineLaw
from controllers.interception.log_coordinates import LogCoordinates
from controllers.interception.nilpotent import Definition2Report, NilpotentModel, check_definition2
from controllers.interception.tip import NumericTIPSolver, TIPLaw
from controllers.registry import ControllerSpec
from envs import systems
from envs.control import Command, ControllerFailure
from envs.drift_free import DriftFreeSystem, Variable

SINUSOID_VARIANTS = ("scaled", "fixed")
SOLVERS = ("closed_form", "numeric")
_TABLE_POINTS = 17


# ------------------------------------------------------------------------------------------
# The subsystem S1 and its nilpotent model
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Chapter4Form:
    """A vehicle's fields in the Chapter-4 ordering and its split into ``S1`` / ``S2``.

    Attributes:
        vehicle: the catalogue system driven.
        ordering: the Chapter-4 ordering inside it.
        fields, symbols: the Chapter-4 fields and symbols.
        s1_size: ``S1`` = the first ``s1_size`` Chapter-4 coordinates.
    """

    vehicle: DriftFreeSystem
    ordering: Ordering
    fields: tuple[sp.Matrix, ...]
    symbols: tuple[sp.Symbol, ...]
    s1_size: int

    @classmethod
    def of(cls, vehicle: DriftFreeSystem, ordering: Ordering, s1_size: int) -> "Chapter4Form":
        """Permute ``vehicle``'s fields and check that ``S1`` is a subsystem: its fields must
        not depend on the ``S2`` coordinates (thesis (4.140), (4.149), (4.155), (4.159))."""
        fields, symbols = ordering.chapter4_fields(vehicle.fields, vehicle.symbols)
        s2 = set(symbols[s1_size:])
        for i, g in enumerate(fields):
            dep = set().union(*(e.free_symbols for e in g[:s1_size])) & s2
            if dep:
                raise ValueError(f"{vehicle.name}: the S1 part of field {i + 1} depends on the "
                                 f"S2 coordinates {sorted(map(str, dep))}; not a decomposition")
        return cls(vehicle, ordering, fields, symbols, s1_size)

    @property
    def s1_symbols(self) -> tuple[sp.Symbol, ...]:
        return self.symbols[: self.s1_size]

    @property
    def s1_fields(self) -> tuple[sp.Matrix, ...]:
        return tuple(sp.Matrix(g[: self.s1_size]) for g in self.fields)

    def s1_system(self) -> DriftFreeSystem:
        """``S1`` as a drift-free system of its own (Chapter-4 inputs)."""
        v = self.vehicle
        states = [v.states[k] for k in self.ordering.state[: self.s1_size]]
        inputs = [v.inputs[j] for j in self.ordering.inputs]
        return DriftFreeSystem(
            name=f"{v.name}:S1", title=f"{v.title}: subsystem S1 in the Chapter-4 ordering",
            source=v.source, states=[Variable(s.name, s.meaning, s.role) for s in states],
            inputs=inputs, fields=self.s1_fields)

    def G(self):
        """Numeric ``G(z)`` of the full Chapter-4 system, shape (n, m)."""
        f = sp.lambdify(self.symbols, sp.Matrix.hstack(*self.fields).tolist(), "math")
        return lambda z: np.array(f(*z), dtype=float)


def s1_model(example: DecompositionExample, approximation: S1Approximation,
             symbols: tuple[sp.Symbol, ...]) -> NilpotentModel:
    """The nilpotent model of ``S1`` the TIP is solved on.

    ``kind == "fields"``: structure constants computed from the approximate fields (which
    must generate a nilpotent algebra on ``example.basis``). ``kind == "declared"``: the
    thesis' stated table and bracket fields, used where the printed fields do not generate it
    (fire truck (4.152)); the TIP law only uses the table.
    """
    fields = approximation.fields(symbols)
    name = f"{example.key}:S1:{approximation.name}"
    if approximation.kind == "fields":
        return NilpotentModel.from_fields(name, fields, symbols, example.basis)
    r = len(example.basis)
    c = [[[sp.Integer(0)] * r for _ in range(r)] for _ in range(r)]
    for (p, q), row in approximation.declared.items():
        for s, v in row.items():
            c[p][q][s] = sp.Integer(v)
            c[q][p][s] = -sp.Integer(v)
    brackets = approximation.declared_fields(symbols)
    basis_fields = tuple(fields) + tuple(brackets)
    if len(basis_fields) != r:
        raise ValueError(f"{name}: declared fields do not match the basis {example.basis}")
    return NilpotentModel(name, tuple(symbols), tuple(fields), tuple(example.basis), basis_fields,
                          tuple(tuple(tuple(row) for row in plane) for plane in c))


def s1_definition2(example: DecompositionExample, approximation: S1Approximation,
                   vehicle: DriftFreeSystem | None = None) -> Definition2Report:
    """Thesis Definition 2 for the ``S1`` approximation against the true ``S1`` fields, for
    the order ``k = 2`` of the model basis (thesis §4.5)."""
    vehicle = vehicle or systems.get(example.system)
    form = Chapter4Form.of(vehicle, example.ordering, example.s1_size)
    return check_definition2(form.s1_fields, approximation.fields(form.s1_symbols),
                             form.s1_symbols, step=2)


# ------------------------------------------------------------------------------------------
# Sinusoid steps
# ------------------------------------------------------------------------------------------


def sinusoid_displacement(G, pattern: SinusoidPattern, gains: dict[str, float], T: float,
                          z0: np.ndarray) -> np.ndarray:
    """``z(T) - z0`` over one period of ``pattern`` on ``z' = G(z) u`` (Chapter-4 ordering;
    DOP853, tolerances 1e-11 / 1e-13)."""
    z0 = np.asarray(z0, float)
    m = G(z0).shape[1]
    u = pattern.inputs(gains, m, T)
    sol = solve_ivp(lambda t, z: G(z) @ u(t), (0.0, T), z0, method="DOP853", rtol=1e-11,
                    atol=1e-13)
    if not sol.success:
        raise ControllerFailure(f"{pattern.source}: sinusoid integration failed: {sol.message}")
    return sol.y[:, -1] - z0


def _tabulated(G, pattern: SinusoidPattern, gains: dict[str, float], T: float,
               n: int) -> np.ndarray:
    """The one-period displacements from the set point with the scaled gain at ``rho`` times
    its value, for the table's ``rho`` in [-1, 1] (rows)."""
    return np.array([sinusoid_displacement(G, pattern, _scaled_gains(gains, pattern, r), T,
                                           np.zeros(n))
                     for r in np.linspace(-1.0, 1.0, _TABLE_POINTS)])


def _scaled_gains(gains: dict[str, float], pattern: SinusoidPattern, rho: float
                  ) -> dict[str, float]:
    """``gains`` with the pattern's scaled gain times ``rho``."""
    g = dict(gains)
    g[pattern.scaled] = rho * g[pattern.scaled]
    return g


@lru_cache(maxsize=64)
def _displacement_table(vehicle: str, example: str, pattern: SinusoidPattern,
                        gains: tuple[tuple[str, float], ...], T: float) -> np.ndarray:
    """:func:`_tabulated` for a catalogue vehicle and one of its examples: a pure function of
    its arguments, computed once per process (each run of a sweep builds the controller
    again, and the integrations are most of its construction)."""
    ex = EXAMPLES[example]
    sys = systems.get(vehicle)
    form = Chapter4Form.of(sys, ex.ordering, ex.s1_size)
    return _tabulated(form.G(), pattern, dict(gains), T, sys.n)


@dataclass
class SinusoidStep:
    """One sinusoid step of the strategy with its one-period displacement table.

    ``table_rho`` / ``table_displacement``: the target coordinate's change over one period
    from the set point when the scaled gain is ``rho * gains[pattern.scaled]`` (the full
    displacement vectors in ``table_vectors``). ``amplitude(target)`` returns the ``rho`` of the
    next period.
    """

    pattern: SinusoidPattern
    gains: dict[str, float]
    T: float
    variant: str
    m: int
    table_rho: np.ndarray = field(init=False)
    table_displacement: np.ndarray = field(init=False)
    table_vectors: np.ndarray = field(init=False)
    _inverse: PchipInterpolator | None = field(init=False, default=None, repr=False)

    def tabulate(self, G, n: int, vehicle: DriftFreeSystem | None = None,
                 example: DecompositionExample | None = None) -> None:
        """Integrate one period from the set point for every ``rho`` of the table (DOP853,
        tolerances 1e-11). With the catalogue's ``vehicle`` and the ``example`` whose ``G`` it
        is, the table is computed once per process (:func:`_displacement_table`)."""
        rho = np.linspace(-1.0, 1.0, _TABLE_POINTS)
        self.table_rho = rho
        if vehicle is not None and example is not None and vehicle is systems.get(vehicle.name):
            self.table_vectors = _displacement_table(
                vehicle.name, example.key, self.pattern, tuple(sorted(self.gains.items())),
                self.T).copy()
        else:
            self.table_vectors = _tabulated(G, self.pattern, self.gains, self.T, n)
        d = self.table_vectors[:, self.pattern.target]
        self.table_displacement = d
        steps = np.diff(d)
        if not (np.all(steps > 0) or np.all(steps < 0)):
            raise ValueError(f"{self.pattern.source}: the one-period displacement of coordinate "
                             f"{self.pattern.target + 1} is not monotone in the gain "
                             f"{self.pattern.scaled}; the scaled variant cannot invert it")
        order = np.argsort(d)
        self._inverse = PchipInterpolator(d[order], rho[order])

    def _gains(self, rho: float) -> dict[str, float]:
        return _scaled_gains(self.gains, self.pattern, rho)

    @property
    def full_displacement(self) -> float:
        """Target displacement per period at the printed gains (``rho = 1``)."""
        return float(self.table_displacement[-1])

    def amplitude(self, target: float) -> float:
        """``rho`` for the next period: the displacement ``-target`` (scaled) or the printed
        magnitude towards zero (fixed); bounded by the printed amplitude ``|rho| <= 1``."""
        direction = -math.copysign(1.0, target) * math.copysign(1.0, self.full_displacement)
        reach = float(np.min(np.abs(self.table_displacement[[0, -1]])))
        if self.variant == "fixed" or abs(target) >= reach:
            return direction
        return float(np.clip(self._inverse(-target), -1.0, 1.0))

    def inputs(self, rho: float):
        """``u(tau)`` of one period at amplitude ``rho`` (Chapter-4 input order)."""
        return self.pattern.inputs(self._gains(rho), self.m, self.T)


# ------------------------------------------------------------------------------------------
# The controller
# ------------------------------------------------------------------------------------------


@dataclass
class DecompositionPeriod:
    """One period of the strategy (an interception period or a sinusoid period).

    Attributes:
        t: start time; ``x``: vehicle state there; ``V = |x|^2 / 2``; ``W = |z_S1|^2 / 2``.
        step: the thesis' step label (``"a"``, ``"b"``, ...); ``kind``: ``"interception"`` or
            ``"sinusoid"``; ``eps``: the tolerance in force; ``cycle``: eps-halving cycle.
        rho: sinusoid amplitude factor (NaN for interception periods).
        interception_error: for an interception period, ``|z_S1(t + T) - prediction|`` once
            it has ended (NaN before, and for sinusoid periods).
    """

    t: float
    x: np.ndarray
    V: float
    W: float
    step: str
    kind: str
    eps: float
    cycle: int
    rho: float = math.nan
    interception_error: float = math.nan


class DecompositionController:
    """The §4.7 strategy: interception for ``S1``, sinusoids for ``S2``, ``eps`` halving.

    Args:
        example: the decomposition example.
        vehicle: the catalogue system driven (the controller uses its ordering).
        interception: the trajectory-interception feedback of ``S1`` (Chapter-4 inputs).
        sinusoids: the sinusoid steps, in strategy order.
        eps0: initial tolerance (``None``: ``eps_fraction * |x0|`` at reset).
        eps_fraction, eps_divisor: see ``eps0``; ``eps := eps / eps_divisor`` per cycle.
        max_step_periods: periods allowed in one step before the controller gives up.
    """

    def __init__(self, example: DecompositionExample, vehicle: DriftFreeSystem,
                 interception: InterceptionController, sinusoids: list[SinusoidStep],
                 eps0: float | None = None, eps_fraction: float = 0.5,
                 eps_divisor: float = 2.0, max_step_periods: int = 100) -> None:
        if eps0 is not None and not eps0 > 0:
            raise ValueError(f"eps0 must be positive or None, got {eps0!r}")
        if not eps_fraction > 0:
            raise ValueError(f"eps_fraction must be positive, got {eps_fraction!r}")
        if not eps_divisor > 1:
            raise ValueError(f"eps_divisor must be > 1, got {eps_divisor!r}")
        if int(max_step_periods) != max_step_periods or max_step_periods < 1:
            raise ValueError(f"max_step_periods must be a positive integer, got "
                             f"{max_step_periods!r}")
        self.example = example
        self.system = vehicle
        self.ordering = example.ordering
        self.interception = interception
        self.T = interception.T
        self.s1 = example.s1_size
        self.eps0, self.eps_fraction, self.eps_divisor = eps0, eps_fraction, eps_divisor
        self.max_step_periods = int(max_step_periods)
        it = iter(sinusoids)
        self.steps: list[tuple[str, SinusoidStep | None]] = []
        for k, s in enumerate(example.steps):
            label = chr(ord("a") + k)
            self.steps.append((label, None) if s == "interception" else (s.step, next(it)))
        self._clear()

    # -- bookkeeping -----------------------------------------------------------------------
    def _clear(self) -> None:
        self.records: list[DecompositionPeriod] = []
        self.eps: float | None = self.eps0
        self._step = 0
        self._cycle = 0
        self._periods_in_step = 0
        self._command: Command | None = None
        self._period_end: float | None = None

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        """Start the strategy at step ``a`` with ``eps = eps0`` (or ``eps_fraction |x0|``)."""
        x0 = np.asarray(x0, float)
        self.interception.reset(self.ordering.to_chapter4(x0)[: self.s1], t0)
        self._clear()
        if self.eps is None:
            self.eps = self.eps_fraction * float(np.linalg.norm(x0))

    @property
    def interception_errors(self) -> np.ndarray:
        """The interception error of every completed interception period, in order."""
        return np.array([r.interception_error for r in self.records
                         if r.kind == "interception" and not math.isnan(r.interception_error)])

    def _close_period(self, t: float, z: np.ndarray, tol: float) -> float:
        """Fill in the interception error of the period that ends at ``t``."""
        if not self.records or self._period_end is None:
            return math.nan
        last = self.records[-1]
        if last.kind != "interception" or abs(t - self._period_end) > tol:
            return math.nan
        predicted = self.interception.records[-1].predicted
        if predicted is None:
            return math.nan
        last.interception_error = float(np.linalg.norm(z[: self.s1] - predicted))
        return last.interception_error

    # -- the feedback ----------------------------------------------------------------------
    def __call__(self, t: float, x: np.ndarray) -> Command:
        x = np.asarray(x, float)
        tol = 1e-9 * max(1.0, self.T)
        if self._period_end is not None and t < self._period_end - tol:
            if self.records[-1].kind == "interception" and self.interception.mode != "held":
                z = self.ordering.to_chapter4(x)
                self._command = self._wrap(self.interception(t, z[: self.s1]), x, z, math.nan)
            return self._command
        z = self.ordering.to_chapter4(x)
        if self.eps is None:  # called without reset
            self.eps = self.eps_fraction * float(np.linalg.norm(x))
        error = self._close_period(t, z, tol)
        return self._next(t, x, z, error)

    def _next(self, t: float, x: np.ndarray, z: np.ndarray, error: float) -> Command:
        # Steps already satisfied are skipped; at most ~1100 halvings reach the smallest float.
        for _ in range(len(self.steps) * 1100):
            if not self.eps > 0.0:
                break
            label, sinusoid = self.steps[self._step]
            if sinusoid is None:
                if float(np.linalg.norm(z[: self.s1])) >= self.eps:
                    return self._interception_period(t, x, z, label, error)
            elif abs(z[sinusoid.pattern.target]) >= self.eps:
                return self._sinusoid_period(t, x, z, label, sinusoid, error)
            self._step += 1
            self._periods_in_step = 0
            if self._step == len(self.steps):
                self._step = 0
                self._cycle += 1
                self.eps /= self.eps_divisor
        # Only the exact set point satisfies every step for every eps: nothing to do.
        self._period_end = t + self.T
        self._command = Command(u=np.zeros(self.system.m), phase="parked",
                                diagnostics=self._diagnostics(x, z, error), until=t + self.T)
        return self._command

    def _count(self, label: str) -> None:
        self._periods_in_step += 1
        if self._periods_in_step > self.max_step_periods:
            raise ControllerFailure(
                f"{self.example.key}: step {label} did not reach eps = {self.eps:.3g} in "
                f"{self.max_step_periods} periods (cycle {self._cycle})")

    def _diagnostics(self, x: np.ndarray, z: np.ndarray, error: float) -> dict[str, float]:
        return {"V": 0.5 * float(x @ x), "W": 0.5 * float(z[: self.s1] @ z[: self.s1]),
                "eps": float(self.eps), "cycle": float(self._cycle),
                "interception_error": error}

    def _wrap(self, inner: Command, x: np.ndarray, z: np.ndarray, error: float) -> Command:
        to_vehicle = self.ordering.to_vehicle_input
        label = self.steps[self._step][0]
        diag = {**self._diagnostics(x, z, error), "excursion": inner.diagnostics["excursion"]}
        if inner.is_feedback:
            # The S1 feedback (Remark 4.4) is a function of the S1 coordinates z[:s1].
            to_chapter4, s1 = self.ordering.to_chapter4, self.s1
            return Command(feedback=lambda t, y: to_vehicle(inner.input(t, to_chapter4(y)[:s1])),
                           phase=label, diagnostics=diag, until=inner.until)
        return Command(u=lambda t: to_vehicle(inner.input(t)), phase=label, diagnostics=diag,
                       until=inner.until)

    def _interception_period(self, t: float, x: np.ndarray, z: np.ndarray, label: str,
                             error: float) -> Command:
        self._count(label)
        inner = self.interception(t, z[: self.s1])
        self.records.append(DecompositionPeriod(t, x.copy(), 0.5 * float(x @ x),
                                                0.5 * float(z[: self.s1] @ z[: self.s1]), label,
                                                "interception", float(self.eps), self._cycle))
        self._period_end = t + self.T
        self._command = self._wrap(inner, x, z, error)
        return self._command

    def _sinusoid_period(self, t: float, x: np.ndarray, z: np.ndarray, label: str,
                         step: SinusoidStep, error: float) -> Command:
        self._count(label)
        rho = step.amplitude(float(z[step.pattern.target]))
        u4 = step.inputs(rho)
        to_vehicle = self.ordering.to_vehicle_input
        self.records.append(DecompositionPeriod(t, x.copy(), 0.5 * float(x @ x),
                                                0.5 * float(z[: self.s1] @ z[: self.s1]), label,
                                                "sinusoid", float(self.eps), self._cycle, rho))
        self._period_end = t + step.T
        diag = {**self._diagnostics(x, z, error), "rho": rho}
        self._command = Command(u=lambda s: to_vehicle(u4(s - t)), phase=label, diagnostics=diag,
                                until=t + step.T)
        return self._command


# ------------------------------------------------------------------------------------------
# Assembly and registry
# ------------------------------------------------------------------------------------------


def _law(example: DecompositionExample, model: NilpotentModel, T: float, printed: bool,
         solver: str) -> TIPLaw:
    if printed:
        if example.thesis_law == "heisenberg":  # (4.145), (4.164)
            return ThesisHeisenbergLaw(model.m, T, 0, 1, 2)
        return ThesisSharedSineLaw(model.m, T, shared=0, partners=(1, 2), coordinates=(3, 4))
    law = SignedAreaLaw(model, T, list(example.loops))
    if solver == "numeric":
        return NumericTIPSolver(LogCoordinates(model), law.ansatz(), T)
    return law


def build(vehicle: DriftFreeSystem, example: DecompositionExample, printed: bool = False, *,
          T: float, k: float, feedback: str = "C2", mode: str = "held",
          solver: str = "closed_form", approximation: str | None = None,
          sinusoid: str | None = None, T_sinusoid: float | None = None,
          eps0: float | None = None, eps_fraction: float = 0.5, eps_divisor: float = 2.0,
          max_step_periods: int = 100, substeps: int = 200,
          **gains: float) -> DecompositionController:
    """The decomposition controller of ``example`` for ``vehicle``.

    Args:
        printed: the thesis' printed TIP coefficients, its printed ``S1`` approximation and
            fixed sinusoids (``interception-thesis``); otherwise the exact law, the default
            approximation and scaled sinusoids.
        T, k: interception period and gain (``a = k v``); ``feedback`` ``"C1"``/``"C2"``;
            ``mode`` ``"held"``/``"continuous"``/``"sampled"`` (Remark 4.4, exact or re-evaluated
            ``substeps`` times per period); ``solver`` ``"closed_form"`` or
            ``"numeric"`` (the generic TIP solver on the same ansatz).
        approximation: the ``S1`` approximation by name.
        sinusoid: ``"scaled"`` or ``"fixed"`` (default by ``printed``).
        T_sinusoid: period of the sinusoid steps (default ``T``).
        eps0, eps_fraction, eps_divisor, max_step_periods: the eps loop.
        gains: the sinusoid gains ``k1``, ``k2``, ... of the example.
    """
    if vehicle.name != example.system:
        raise ValueError(f"example {example.key} drives {example.system!r}, not {vehicle.name!r}")
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; valid: {', '.join(SOLVERS)}")
    variant = sinusoid or ("fixed" if printed else "scaled")
    if variant not in SINUSOID_VARIANTS:
        raise ValueError(f"unknown sinusoid variant {variant!r}; valid: "
                         f"{', '.join(SINUSOID_VARIANTS)}")
    needed = {g for p in example.patterns for g in p.gains}
    missing, extra = needed - set(gains), set(gains) - needed
    if missing or extra:
        raise ValueError(f"{example.key}: sinusoid gains must be {', '.join(sorted(needed))}; "
                         f"missing {sorted(missing)}, unknown {sorted(extra)}")
    name = approximation or (example.printed_approximation if printed
                             else example.approximations[0].name)
    approx = example.approximation(name)
    form = Chapter4Form.of(vehicle, example.ordering, example.s1_size)
    model = s1_model(example, approx, form.s1_symbols)
    law = _law(example, model, T, printed, solver)
    extension = Extension(form.s1_fields, form.s1_symbols, example.extension)
    to_model = np.column_stack([model.word_coefficients(w) for w in example.extension])
    fb = ExtensionFeedback(extension, law=feedback, gain=k)
    inner = InterceptionController(form.s1_system(), fb, law, to_model, T, mode=mode,
                                   substeps=substeps)
    G = form.G()
    Ts = float(T if T_sinusoid is None else T_sinusoid)
    steps = []
    for p in example.patterns:
        step = SinusoidStep(p, {g: float(gains[g]) for g in p.gains}, Ts, variant, vehicle.m)
        step.tabulate(G, vehicle.n, vehicle, example)
        steps.append(step)
    return DecompositionController(example, vehicle, inner, steps, eps0=eps0,
                                   eps_fraction=eps_fraction, eps_divisor=eps_divisor,
                                   max_step_periods=max_step_periods)


def _registry_defaults(example: DecompositionExample, printed: bool) -> dict[str, Any]:
    d = dict(example.defaults)
    approx = example.printed_approximation if printed else example.approximations[0].name
    return {"T": d.pop("T"), "k": d.pop("k"), "feedback": "C2", "mode": "held",
            "solver": "closed_form", "approximation": approx,
            "sinusoid": "fixed" if printed else "scaled", "T_sinusoid": d.pop("T_sinusoid", None),
            "eps0": None, "eps_fraction": 0.5, "eps_divisor": 2.0, "max_step_periods": 100,
            "substeps": 200, **d}


def _factory(example: DecompositionExample, printed: bool):
    def make(system: DriftFreeSystem, **params: Any) -> DecompositionController:
        return build(system, example, printed, **params)
    return make


def _entries() -> list[ControllerSpec]:
    out = []
    for ex in EXAMPLES.values():
        out.append(ControllerSpec(
            system=ex.system, name="interception", family="interception", section=ex.section,
            summary="decomposition: trajectory interception on S1 (exact signed-area law on the "
                    f"{ex.approximations[0].name} approximation) + scaled sinusoids for S2, "
                    "eps halving",
            factory=_factory(ex, False), defaults=_registry_defaults(ex, False),
            sampled_defaults=dict(SAMPLED_DEFAULTS.get(ex.system, {}))))
        out.append(ControllerSpec(
            system=ex.system, name="interception-thesis", family="interception",
            section=ex.section,
            summary="decomposition with the thesis' printed S1 coefficients, printed S1 "
                    "approximation and fixed-gain sinusoids: a documented known failure",
            factory=_factory(ex, True), defaults=_registry_defaults(ex, True)))
    return out


ENTRIES: list[ControllerSpec] = _entries()
