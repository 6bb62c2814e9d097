"""A drift-free control system ``x' = G(x) u = sum_i g_i(x) u_i`` (thesis Ch. 1).

:class:`DriftFreeSystem` holds one model: its states and inputs in the thesis' order with the
meaning of each, its vector fields as sympy column vectors, its valid domain, its thesis cases
and approximations. It is immutable; ``G(x)`` is lambdified once per system. The catalogue of
the thesis' models is ``envs.systems``.

Conventions (thesis Appendix A): ``[f, g] = (dg/dx) f - (df/dx) g``; the set point is the origin
of the listed coordinates.

The valid domain of a model is the connected component, containing the set point, of the set
where its equations are defined and its rank condition holds with the thesis' chosen fields
(e.g. ``|phi| < pi/2`` for the car). It is given as strict inequalities ``h(x) > 0``; the margin
``min h(x)`` is a continuous function whose zero crossing the ideal-model simulator locates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
import sympy as sp

from envs.printing import plain_names, print_entry, returns

__all__ = [
    "Variable",
    "Case",
    "Constraint",
    "Approximation",
    "DriftFreeSystem",
    "DomainError",
    "ROLES",
    "ReferencePoint",
    "Drawing",
    "ParkingTolerance",
]

ROLES = ("position", "angle", "heading", "steering", "trailer_heading", "trailer_steering",
         "roll", "pitch", "yaw")
"""What a state is: ``position`` (any state that is not an angle; for a vehicle a coordinate of
its reference point), or an angle: ``heading`` (the direction a vehicle drives forward in),
``steering`` (a virtual steering angle of the front axle), ``trailer_heading`` and
``trailer_steering`` (the heading and the tiller steering angle of a hitched trailer), ``roll``,
``pitch``, ``yaw`` (Z-Y-X Euler angles of a body in space), ``angle`` (any other angle)."""


class DomainError(ValueError):
    """A state that is not a finite vector of the right length inside the model's domain."""


@dataclass(frozen=True)
class Variable:
    """A state or input: its symbol name, what it means physically (with its unit) and, for a
    state, its role (:data:`ROLES`; an input keeps the default)."""

    name: str
    meaning: str
    role: str = "position"

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"variable {self.name}: unknown role {self.role!r}; valid roles: "
                             f"{', '.join(ROLES)}")

    @property
    def is_angle(self) -> bool:
        """Whether the state is an angle [rad] (every role but ``position``)."""
        return self.role != "position"


@dataclass(frozen=True)
class ReferencePoint:
    """Which states locate the system's reference point in the plane (or space).

    Attributes:
        position: indices of the position states (the vehicles' x, y; for a system without a
            vehicle every state that is not an angle, possibly none).
        heading: index of the heading whose direction is "forward" (``None``: no vehicle
            heading; cusps are then reversals of the direction of motion).
    """

    position: tuple[int, ...]
    heading: int | None


@dataclass(frozen=True)
class Drawing:
    """How a recording draws the ideal model of a system, posed from the state roles.

    Attributes:
        kind: ``point`` (a marker at the first three positions), ``hull`` (a hull at three
            positions turned by roll, pitch and yaw), ``unicycle`` (a differential-drive body
            at the position with the heading) or ``car`` (a body at the rear-axle midpoint
            with a front axle ``wheelbase`` ahead, turned by the steering angle; with a
            trailer ``trailer_length`` behind the hitch when the system has a trailer
            heading, its axle steered when it has a trailer steering angle).
        prefix: prefix of the car's body names (``car_``, ``cab_``).
        wheelbase, trailer_length: the thesis geometry [m].
    """

    kind: str = "point"
    prefix: str = ""
    wheelbase: float = 1.0
    trailer_length: float = 1.0

    KINDS = ("point", "hull", "unicycle", "car")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise ValueError(f"unknown drawing {self.kind!r}; valid: {', '.join(self.KINDS)}")


@dataclass(frozen=True)
class ParkingTolerance:
    """When a final state counts as parked: every position within ``position`` [m] of the set
    point and every angle within ``angle_deg`` [deg]."""

    position: float = 0.02
    angle_deg: float = 1.0

    @property
    def angle(self) -> float:
        """``angle_deg`` in radians."""
        return math.radians(self.angle_deg)


@dataclass(frozen=True)
class Constraint:
    """One inequality ``expr > 0`` of the valid domain, with the reason it is needed."""

    expr: sp.Expr
    reason: str


@dataclass(frozen=True)
class Case:
    """A thesis case: initial condition, parameters, and what the thesis reports.

    ``x0_stated`` is False where the thesis gives no initial condition (only figures); then
    ``x0`` is a start of ours (a "Check:" start of the spec where one exists) and ``x0_note``
    says where it comes from.
    """

    name: str
    x0: tuple[float, ...]
    x0_stated: bool
    source: str
    reported: str
    params: Mapping[str, float] = field(default_factory=dict)
    x0_note: str = ""


@dataclass(frozen=True)
class Approximation:
    """An approximate model the thesis builds its controller on (same states and inputs)."""

    name: str
    fields: tuple[sp.Matrix, ...]
    source: str
    note: str = ""


class DriftFreeSystem:
    """A drift-free control system ``x' = sum_i g_i(x) u_i`` on a domain of ``R^n``.

    Args:
        name: catalogue name (``envs/systems.py``, ``docs/thesis/models.md``).
        title: one line of what it is.
        source: thesis equations and sections.
        states, inputs: the variables in the thesis' order.
        fields: the columns g_1..g_m as sympy ``Matrix`` of shape (n, 1) over ``symbols``.
        domain: inequalities ``h > 0`` that define the valid domain.
        cases: thesis cases by name.
        approximations: approximate models of the thesis, by name.
        brackets: the Lie brackets the thesis lists for its rank condition, by name
            (e.g. ``"[g1,g2]"``), as sympy columns; with the input fields they span ``R^n``.
        nilpotent_depth: depth at which all brackets vanish (``None``: not nilpotent), as the
            spec states; tests check it with ``controllers.lie``.
        notes: corrections of the printed text that concern the model.
        drawing: how a recording draws its ideal model (:class:`Drawing`).
        parking_tolerance: when a final state counts as parked (:class:`ParkingTolerance`).

    Attributes (derived): ``reference_point`` (:class:`ReferencePoint`: the states that are not
    angles, and the state with the role ``heading``).
    """

    def __init__(
        self,
        name: str,
        title: str,
        source: str,
        states: Sequence[Variable],
        inputs: Sequence[Variable],
        fields: Sequence[sp.Matrix],
        domain: Sequence[Constraint] = (),
        cases: Iterable[Case] = (),
        approximations: Iterable[Approximation] = (),
        brackets: Mapping[str, sp.Matrix] | None = None,
        nilpotent_depth: int | None = None,
        notes: Sequence[str] = (),
        drawing: Drawing = Drawing(),
        parking_tolerance: ParkingTolerance = ParkingTolerance(),
    ) -> None:
        self.name = name
        self.title = title
        self.source = source
        self.states = tuple(states)
        self.inputs = tuple(inputs)
        self.symbols = tuple(sp.Symbol(v.name, real=True) for v in self.states)
        self.fields = tuple(sp.Matrix(g) for g in fields)
        self.domain = tuple(domain)
        self.cases = MappingProxyType({c.name: c for c in cases})
        self.approximations = MappingProxyType({a.name: a for a in approximations})
        self.brackets = MappingProxyType(dict(brackets or {}))
        self.nilpotent_depth = nilpotent_depth
        self.notes = tuple(notes)
        self.drawing = drawing
        self.parking_tolerance = parking_tolerance
        headings = self.indices("heading")
        if len(headings) > 1:
            raise ValueError(f"{name}: more than one state has the role heading")
        self.reference_point = ReferencePoint(
            tuple(i for i, v in enumerate(self.states) if not v.is_angle),
            headings[0] if headings else None)
        n, m = self.n, self.m
        for i, g in enumerate(self.fields):
            if g.shape != (n, 1):
                raise ValueError(f"{name}: field g{i + 1} has shape {g.shape}, expected ({n}, 1)")
        free = set().union(*(g.free_symbols for g in self.fields)) - set(self.symbols)
        if free:
            raise ValueError(f"{name}: fields use symbols {free} that are not states")
        for c in self.cases.values():
            if len(c.x0) != n:
                raise ValueError(f"{name}: case {c.name} has x0 of length {len(c.x0)}")
        self.set_point = np.zeros(n)
        self.G_sym = sp.Matrix.hstack(*self.fields)
        # Scalar ``math`` code is ~10x faster than numpy for one small matrix (a few µs a call).
        self._G_scalar = sp.lambdify(self.symbols, self.G_sym.tolist(), modules="math")
        self._G_batch: Callable | None = None
        self._euler: Callable | None = None
        self._held_steps: dict[tuple[int, ...], Callable] = {}
        self._finite_entries: bool | None = None
        self._support: tuple[tuple[int, ...], ...] | None = None
        if self.domain:
            exprs = [c.expr for c in self.domain]
            self._margins = sp.lambdify(self.symbols, exprs, modules="math")
        else:
            self._margins = None

    # -- sizes and names -------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def m(self) -> int:
        return len(self.inputs)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.inputs)

    def indices(self, role: str) -> tuple[int, ...]:
        """The indices of the states with ``role`` (:data:`ROLES`), in state order."""
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; valid roles: {', '.join(ROLES)}")
        return tuple(i for i, v in enumerate(self.states) if v.role == role)

    @property
    def angle_mask(self) -> np.ndarray:
        """True for the states that are angles (for error reports in degrees)."""
        return np.array([v.is_angle for v in self.states])

    def __repr__(self) -> str:
        return f"DriftFreeSystem({self.name!r}, n={self.n}, m={self.m})"

    # -- numerics --------------------------------------------------------------------------
    def G(self, x: np.ndarray | Sequence[float]) -> np.ndarray:
        """The n×m input matrix ``[g_1(x) … g_m(x)]`` at one state (no domain check)."""
        return np.array(self._G_scalar(*x), dtype=float)

    def G_rows(self, x: np.ndarray | Sequence[float]) -> list[list[float]]:
        """``G(x)`` as its rows of plain numbers (the entries of :meth:`G`, without building an
        array: for per-tick arithmetic on a few floats)."""
        return self._G_scalar(*(x.tolist() if isinstance(x, np.ndarray) else x))

    @property
    def G_support(self) -> tuple[tuple[int, ...], ...]:
        """For each row of ``G``, the inputs whose field has a component there that is not
        identically zero (as written); computed once."""
        if self._support is None:
            self._support = tuple(tuple(j for j in range(self.m) if self.G_sym[i, j] != 0)
                                  for i in range(self.n))
        return self._support

    def euler_step(self, x: Sequence[float], u: Sequence[float], h: float) -> list[float]:
        """``x + h * (G(x) @ u)`` as plain floats, with the bits of numpy's expression.

        numpy's matrix product (BLAS) may fuse a multiply and an add, which a plain sum of
        products does not reproduce; but a row with at most one nonzero product is that
        product whatever the order and fusion, and a row of zero products is ``+0`` (the sum
        starts from ``+0``). Where every row of ``G`` has one nonzero entry as written (the
        vehicles: unicycle, car, trailer robot, fire truck) the step is one generated function
        of ``x``, ``u``, ``h`` (each entry printed as :meth:`G` prints it), used while no
        component of ``x`` is a zero (``-0 + h * -0`` is ``-0``, numpy's ``-0 + h * +0`` is
        ``+0``) and ``u`` is finite; otherwise row by row, and numpy's product where a row has
        two nonzero products.
        """
        euler = self._euler
        if euler is None:
            euler = self._euler = self._euler_function()
        if euler is not False and 0.0 not in x:
            total = sum(u)
            if total - total == 0.0:  # every input finite
                return euler(*x, u, h)
        out = []
        for xi, row, cols in zip(x, self.G_rows(x), self.G_support):
            if len(cols) == 1 and xi != 0.0:
                # a zero rate leaves a nonzero xi unchanged whatever the sign of the zero
                out.append(xi + h * (row[cols[0]] * u[cols[0]]))
                continue
            rate = 0.0
            for g, v in zip(row, u):
                term = g * v
                if term != 0.0:
                    if rate != 0.0:
                        xa = np.array(x, dtype=float)
                        return (xa + h * (self.G(xa) @ np.array(u, dtype=float))).tolist()
                    rate = term
            out.append(xi + h * rate)
        return out

    def euler_steps(self, x: Sequence[float], u: Sequence[float], h: float,
                    steps: int) -> list[float]:
        """``steps`` successive :meth:`euler_step` of length ``h`` with the input ``u`` held
        (the same numbers; the input is tested once for all steps). ``x`` itself for no step."""
        euler = self._euler
        if euler is None:
            euler = self._euler = self._euler_function()
        total = sum(u)
        if euler is False or total - total != 0.0:  # no generated step, or an input not finite
            for _ in range(steps):
                x = self.euler_step(x, u, h)
            return x
        for _ in range(steps):
            x = euler(*x, u, h) if 0.0 not in x else self.euler_step(x, u, h)
        return x

    def held_euler_step(self, u: Sequence[float]) -> Callable[[Sequence[float], float],
                                                              list[float]]:
        """``(x, h) -> euler_step(x, u, h)`` for one input ``u`` held fixed, with its bits.

        Where the generated step of :meth:`euler_step` applies to ``x`` (no zero component,
        every row of ``G`` one nonzero entry) and ``x`` is finite, a row whose input is zero
        is ``x_i + h * (g_i(x) * 0) = x_i``, since ``g_i(x)`` is finite there: ``G``'s entries
        are polynomials and ``sin``, ``cos``, ``tan``, ``sec`` of them (checked; otherwise
        every row is evaluated). The function generated for ``u`` therefore evaluates only
        the rows of its nonzero inputs; other states take :meth:`euler_step`.
        """
        u = [float(v) for v in u]
        euler_step = self.euler_step
        euler = self._euler
        if euler is None:
            euler = self._euler = self._euler_function()
        total = sum(u)
        if euler is False or total - total != 0.0:
            return lambda x, h: euler_step(x, u, h)
        if self._finite_entries is None:
            self._finite_entries = self._entries_finite()
        zero = tuple(j for j, v in enumerate(u) if v == 0.0) if self._finite_entries else ()
        held = self._held_steps.get(zero)
        if held is None:
            held = self._held_steps[zero] = self._compile_euler(self._euler_source(zero))

        def step(x: Sequence[float], h: float) -> list[float]:
            if 0.0 not in x:
                s = sum(x)
                if s - s == 0.0:  # every component finite
                    return held(*x, u, h)
            return euler_step(x, u, h)

        return step

    def _entries_finite(self) -> bool:
        """Whether every entry of ``G`` is finite at every finite state: built of sums,
        products, nonnegative integer powers and ``sin``, ``cos``, ``tan``, ``sec`` (a float
        is never a zero of ``cos``)."""
        for entry in self.G_sym:
            for node in sp.preorder_traversal(entry):
                if isinstance(node, sp.Function) and not isinstance(
                        node, (sp.sin, sp.cos, sp.tan, sp.sec)):
                    return False
                if isinstance(node, sp.Pow) and not (node.exp.is_Integer and node.exp >= 0):
                    return False
                if not isinstance(node, (sp.Function, sp.Pow, sp.Add, sp.Mul, sp.Symbol,
                                         sp.Number)):
                    return False
        return True

    def _euler_source(self, zero: tuple[int, ...]) -> str | None:
        """The source of the generated step, the rows of the inputs ``zero`` left as ``x_i``
        (:meth:`held_euler_step`); ``None`` where a row of ``G`` has other than one nonzero
        entry, a state name is not a plain identifier or ``G``'s code is printed otherwise."""
        names = plain_names(self.symbols)
        if names is None or any(len(cols) != 1 for cols in self.G_support):
            return None
        # G's entries as G's generated source ("math" code) writes them
        matrix = "[" + ", ".join("[" + ", ".join(print_entry(e) for e in row) + "]"
                                 for row in self.G_sym.tolist()) + "]"
        if not returns(self._G_scalar, matrix):
            return None
        rows = [name if cols[0] in zero else
                f"{name} + _h*(({print_entry(self.G_sym[i, cols[0]])})*_u[{cols[0]}])"
                for i, (name, cols) in enumerate(zip(names, self.G_support))]
        return f"def _euler({', '.join(names)}, _u, _h):\n    return [{', '.join(rows)}]\n"

    def _compile_euler(self, source: str) -> Callable:
        namespace = dict(self._G_scalar.__globals__)
        exec(compile(source, f"<{self.name} euler step>", "exec"), namespace)
        return namespace["_euler"]

    def _euler_function(self) -> Callable | bool:
        """The generated step of :meth:`euler_step`, or ``False`` where a row of ``G`` has
        other than one nonzero entry (or a state name is not a plain identifier)."""
        source = self._euler_source(())
        return False if source is None else self._compile_euler(source)

    def G_batch(self, X: np.ndarray) -> np.ndarray:
        """``G`` at many states: ``X`` of shape (N, n) gives an array (N, n, m).

        Each entry of ``G`` is evaluated once over all N states with numpy (the expressions of
        :meth:`G`; numpy's elementary functions may differ from ``math``'s in the last bit)."""
        if self._G_batch is None:
            self._G_batch = sp.lambdify(self.symbols, self.G_sym.tolist(), modules="numpy")
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.n:
            raise ValueError(f"{self.name}: states must have shape (N, {self.n}) "
                             f"({', '.join(self.state_names)}), got {X.shape}")
        out = np.empty((X.shape[0], self.n, self.m))
        for i, row in enumerate(self._G_batch(*X.T)):
            for j, entry in enumerate(row):
                out[:, i, j] = entry  # a constant entry is a scalar: it broadcasts
        return out

    def f(self, x: np.ndarray | Sequence[float], u: np.ndarray | Sequence[float]) -> np.ndarray:
        """The velocity ``x' = G(x) u``."""
        return self.G(x) @ np.asarray(u, dtype=float)

    def margin(self, x: np.ndarray | Sequence[float]) -> float:
        """``min_k h_k(x)`` over the domain inequalities (``inf`` for a model valid on R^n)."""
        if self._margins is None:
            return math.inf
        return float(min(self._margins(*x)))

    def in_domain(self, x: np.ndarray | Sequence[float]) -> bool:
        return self.margin(x) > 0.0

    def check_state(self, x: np.ndarray | Sequence[float], what: str = "state") -> np.ndarray:
        """Return ``x`` as a float vector, or raise :class:`DomainError` saying what is wrong."""
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise DomainError(f"{self.name}: {what} {x!r} is not a numeric vector") from exc
        if arr.shape != (self.n,):
            raise DomainError(
                f"{self.name}: {what} must have {self.n} components "
                f"({', '.join(self.state_names)}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise DomainError(f"{self.name}: {what} {arr.tolist()} has NaN or infinite components")
        if self._margins is not None:
            values = self._margins(*arr)
            bad = [c for c, v in zip(self.domain, values) if not v > 0.0]
            if bad:
                raise DomainError(
                    f"{self.name}: {what} {arr.tolist()} is outside the valid domain: "
                    + "; ".join(f"needs {sp.sstr(c.expr)} > 0 ({c.reason})" for c in bad)
                )
        return arr

    def check_input(self, u: np.ndarray | Sequence[float]) -> np.ndarray:
        """Return ``u`` as a float vector of length m, or raise ``ValueError``."""
        arr = np.asarray(u, dtype=float)
        if arr.shape != (self.m,):
            raise ValueError(
                f"{self.name}: input must have {self.m} components "
                f"({', '.join(self.input_names)}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{self.name}: input {arr.tolist()} has NaN or infinite components")
        return arr

    # -- description ---------------------------------------------------------------------
    def describe(self) -> dict:
        """A JSON-ready description (used by ``nhpark systems``)."""
        return {
            "name": self.name,
            "title": self.title,
            "source": self.source,
            "n": self.n,
            "m": self.m,
            "states": [{"name": v.name, "meaning": v.meaning} for v in self.states],
            "inputs": [{"name": v.name, "meaning": v.meaning} for v in self.inputs],
            "fields": [[sp.sstr(e) for e in g] for g in self.fields],
            "brackets": {k: [sp.sstr(e) for e in b] for k, b in self.brackets.items()},
            "domain": [f"{sp.sstr(c.expr)} > 0" for c in self.domain],
            "nilpotent_depth": self.nilpotent_depth,
            "cases": [
                {
                    "name": c.name,
                    "x0": list(c.x0),
                    "x0_stated": c.x0_stated,
                    "params": dict(c.params),
                    "source": c.source,
                }
                for c in self.cases.values()
            ],
            "approximations": sorted(self.approximations),
        }
