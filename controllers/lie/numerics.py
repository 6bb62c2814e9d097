"""Numerics of ``controllers.lie``: lambdified fields, the rank condition, coordinates of a field
in a basis and multiplication tables (thesis §1.2, Appendix A; Ch. 3-4 tables).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Iterator, Mapping, Sequence

import numpy as np
import scipy.linalg
import sympy as sp

from controllers.lie.algebra import (
    CONSTANT_RTOL,
    FieldLike,
    as_field,
    cached_bracket,
    evaluate_at_probes,
    field_tuple,
    is_zero_field,
    probe_points,
    symbol_tuple,
    tidy,
)
from envs.printing import plain_names, print_entry, returns

if TYPE_CHECKING:  # only for type hints: the numerics must not need the catalogue at import time
    from envs.drift_free import DriftFreeSystem

__all__ = [
    "lambdify_field",
    "lambdify_projection",
    "dot",
    "dot_function",
    "field_matrix_function",
    "singular_values_at",
    "rank_at",
    "RankConditionResult",
    "rank_condition",
    "express_in_basis",
    "MultiplicationTable",
    "multiplication_table",
]


# --------------------------------------------------------------------------------------------
# Numerics: lambdified fields, rank
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1024)
def _scalar_matrix_function(fields: tuple[sp.ImmutableMatrix, ...],
                            symbols: tuple[sp.Symbol, ...]) -> Callable:
    rows = sp.Matrix.hstack(*fields).tolist()
    # The ``math`` backend is several times faster than numpy for one small matrix.
    return sp.lambdify(symbols, rows, modules="math")


def lambdify_field(f: FieldLike,
                   symbols: Sequence[sp.Symbol]) -> Callable[[np.ndarray], np.ndarray]:
    """A fast numeric version of the field: ``x -> np.ndarray`` of shape ``(n,)``."""
    syms = symbol_tuple(symbols)
    col = as_field(f, len(syms))
    fn = _scalar_matrix_function((col,), syms)
    n = len(syms)

    def field_at(x: np.ndarray | Sequence[float]) -> np.ndarray:
        if len(x) != n:
            raise ValueError(f"state must have {n} components, got {len(x)}")
        return np.array(fn(*x), dtype=float).reshape(n)

    return field_at


@functools.lru_cache(maxsize=64)
def dot_function(n: int) -> Callable[[Sequence[float], Sequence[float]], float]:
    """``(a, b) -> a^T b`` for vectors of length ``n`` in plain floats, with the bits of
    ``float(np.dot(a, b))``, as one generated expression (no loop, no length check).

    numpy's dot of short float vectors adds the products in order to ``+0`` (a single
    product it returns as it is, with its sign of zero); the expression makes the same
    additions in the same order (``tests/controllers/guiding/test_float_arithmetic.py``
    compares the bytes).
    """
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"dot_function needs a length n >= 1, got {n!r}")
    namespace: dict = {}
    exec(compile(f"def _dot(a, b):\n    return {_dot_expression(n, 'a', 'b')}\n",
                 f"<dot of length {n}>", "exec"), namespace)
    return namespace["_dot"]


def _dot_expression(n: int, a: str, b: str | Sequence[str]) -> str:
    """The source of :func:`dot_function`'s expression for the sequences named ``a``, ``b``
    (``b`` also as the source of each of its entries)."""
    bs = [f"{b}[{i}]" for i in range(n)] if isinstance(b, str) else list(b)
    terms = " + ".join(f"{a}[{i}] * {bs[i]}" for i in range(n))
    return f"float({terms})" if n == 1 else f"float(0.0 + {terms})"


def dot(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """``a^T b`` of two short vectors in plain floats (:func:`dot_function` of their length)."""
    if len(a) != len(b):
        raise ValueError(f"dot of vectors of lengths {len(a)} and {len(b)}")
    return dot_function(len(a))(a, b)


@functools.lru_cache(maxsize=1024)
def _scalar_vector_function(f: sp.ImmutableMatrix, symbols: tuple[sp.Symbol, ...]) -> Callable:
    # The entries of one field as a flat list, printed as in _scalar_matrix_function.
    return sp.lambdify(symbols, list(f), modules="math")


def lambdify_projection(f: FieldLike,
                        symbols: Sequence[sp.Symbol]) -> Callable[[Sequence[float]], float]:
    """``x -> x^T f(x)`` (the rate of ``|x|^2 / 2`` along ``f``) as one float, with the bits of
    ``float(np.dot(x, lambdify_field(f, symbols)(x)))``, without building arrays (for the
    per-call guards of a sampled loop)."""
    syms = symbol_tuple(symbols)
    col = as_field(f, len(syms))
    fn = _scalar_vector_function(col, syms)
    n = len(syms)
    # x^T f(x) as dot_function's expression over x and the entries of f at x, in one function;
    # the entries inline as lambdify printed them (evaluated in its namespace) where its code
    # is that, else through the lambdified field
    names = plain_names(syms)
    entries = [print_entry(e) for e in col]
    check = (f"    if len(_x) != {n}:\n"
             f"        raise ValueError(f'state must have {n} components, got {{len(_x)}}')\n")
    if names is not None and returns(fn, "[" + ", ".join(entries) + "]"):
        source = (f"def projection_at(_x):\n{check}    {', '.join(names)}, = _x\n"
                  f"    return {_dot_expression(n, '_x', [f'({e})' for e in entries])}\n")
        namespace = dict(fn.__globals__)
    else:
        source = (f"def projection_at(_x):\n{check}    _f = _field(*_x)\n"
                  f"    return {_dot_expression(n, '_x', '_f')}\n")
        namespace = {"_field": fn}
    exec(compile(source, "<projection on a field>", "exec"), namespace)
    return namespace["projection_at"]


def field_matrix_function(fields: Sequence[FieldLike],
                          symbols: Sequence[sp.Symbol]) -> Callable[[np.ndarray], np.ndarray]:
    """``x -> [f_1(x) ... f_k(x)]`` as an ``(n, k)`` array, lambdified once."""
    syms = symbol_tuple(symbols)
    cols = field_tuple(fields, len(syms))
    if not cols:
        raise ValueError("need at least one field")
    fn = _scalar_matrix_function(cols, syms)
    n = len(syms)

    def matrix_at(x: np.ndarray | Sequence[float]) -> np.ndarray:
        if len(x) != n:
            raise ValueError(f"state must have {n} components, got {len(x)}")
        return np.array(fn(*x), dtype=float).reshape(n, len(cols))

    return matrix_at


def singular_values_at(fields: Sequence[FieldLike], symbols: Sequence[sp.Symbol],
                       x: np.ndarray | Sequence[float]) -> np.ndarray:
    """Singular values (descending) of the matrix of ``fields`` at the state ``x``."""
    return np.linalg.svd(field_matrix_function(fields, symbols)(x), compute_uv=False)


def rank_at(fields: Sequence[FieldLike], symbols: Sequence[sp.Symbol],
            x: np.ndarray | Sequence[float], rtol: float = 1e-9) -> int:
    """Numeric rank of ``span{fields}`` at ``x``: singular values above ``rtol * s_max``.

    The rank condition of the thesis (§1.2) holds at ``x`` when this equals ``n``.
    """
    sv = singular_values_at(fields, symbols, x)
    if not np.all(np.isfinite(sv)):
        raise ValueError(f"fields are not finite at x = {list(np.asarray(x, float))}")
    if sv.size == 0 or sv[0] == 0.0:
        return 0
    return int(np.sum(sv > rtol * sv[0]))


@dataclass(frozen=True)
class RankConditionResult:
    """Outcome of :func:`rank_condition` on sampled states of a system's domain.

    Attributes:
        holds: the fields span ``R^n`` at every sampled state.
        n_samples: number of states checked (the set point first, when inside the domain).
        field_names: the fields used, in column order (``g1..gm``, then bracket words).
        min_singular_value: smallest n-th singular value seen (0 if fewer than n fields).
        min_relative_singular_value: smallest ``s_n / s_1`` seen (worst conditioning).
        worst_point: the state where ``s_n / s_1`` is smallest.
        n_failures: number of sampled states where the rank is below ``n``.
    """

    holds: bool
    n_samples: int
    field_names: tuple[str, ...]
    min_singular_value: float
    min_relative_singular_value: float
    worst_point: tuple[float, ...]
    n_failures: int


def _named_fields(system: "DriftFreeSystem",
                  extra_fields: Mapping[str, FieldLike] | Sequence[FieldLike] | None,
                  ) -> tuple[list[str], list[sp.ImmutableMatrix]]:
    names = [f"g{i + 1}" for i in range(system.m)]
    cols = [as_field(g, system.n) for g in system.fields]
    if extra_fields is None:
        extra: Mapping[str, FieldLike] = dict(system.brackets)
    elif isinstance(extra_fields, Mapping):
        extra = extra_fields
    else:
        extra = {f"extra{k + 1}": f for k, f in enumerate(extra_fields)}
    for name, f in extra.items():
        names.append(str(name))
        cols.append(as_field(f, system.n))
    return names, cols


def rank_condition(
    system: "DriftFreeSystem",
    extra_fields: Mapping[str, FieldLike] | Sequence[FieldLike] | None = None,
    n_samples: int = 200,
    seed: int = 0,
    half_width: float | Sequence[float] = 1.0,
    boundary_margin: float = 0.05,
    rtol: float = 1e-8,
) -> RankConditionResult:
    """Check the rank condition (thesis §1.2: the listed fields span ``R^n``) on the domain.

    The fields are the system's inputs ``g1..gm`` plus ``extra_fields`` (by default the
    brackets the catalogue lists for the rank condition, ``system.brackets``). States are drawn
    uniformly from the box ``|x_k| <= half_width_k`` (seeded by ``seed``), keeping those with
    ``system.margin(x) > boundary_margin``; the set point is always the first sample when it
    lies in the domain (it is where several systems need their deepest bracket, e.g. the
    hopping robot at ``x2 = 0``). The rank at a state counts singular values above
    ``rtol * s_max``.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be at least 1, got {n_samples}")
    names, cols = _named_fields(system, extra_fields)
    n = system.n
    widths = np.broadcast_to(np.asarray(half_width, dtype=float), (n,))
    if np.any(widths <= 0):
        raise ValueError(f"half_width must be positive, got {half_width!r}")
    matrix_at = field_matrix_function(cols, system.symbols)
    rng = np.random.default_rng(seed)

    def candidates() -> Iterator[np.ndarray]:
        yield np.asarray(system.set_point, dtype=float)
        for _ in range(1000):
            yield from rng.uniform(-widths, widths, size=(max(n_samples, 16), n))

    accepted = 0
    failures = 0
    min_sv = np.inf
    min_rel = np.inf
    worst = np.asarray(system.set_point, dtype=float)
    for x in candidates():
        if accepted >= n_samples:
            break
        if not system.margin(x) > boundary_margin:
            continue
        accepted += 1
        sv = np.linalg.svd(matrix_at(x), compute_uv=False)
        if not np.all(np.isfinite(sv)):
            raise ValueError(f"{system.name}: fields are not finite at x = {x.tolist()}")
        s_n = sv[n - 1] if sv.size >= n else 0.0
        rel = s_n / sv[0] if sv[0] > 0 else 0.0
        if not (sv.size >= n and s_n > rtol * sv[0]):
            failures += 1
        min_sv = min(min_sv, s_n)
        if rel < min_rel:
            min_rel, worst = rel, x.copy()
    if accepted < n_samples:
        raise ValueError(
            f"{system.name}: only {accepted} of {n_samples} sampled states lie in the domain "
            f"with margin > {boundary_margin}; reduce half_width or boundary_margin"
        )
    return RankConditionResult(
        holds=failures == 0,
        n_samples=accepted,
        field_names=tuple(names),
        min_singular_value=float(min_sv),
        min_relative_singular_value=float(min_rel),
        worst_point=tuple(float(v) for v in worst),
        n_failures=failures,
    )


# --------------------------------------------------------------------------------------------
# Coordinates of a field in a basis; multiplication tables
# --------------------------------------------------------------------------------------------


def _constant_candidates(coefficients: np.ndarray) -> list[sp.Expr] | None:
    """Rational constants if the coefficients found at the probes agree, else None."""
    spread = np.max(np.abs(coefficients - coefficients[0]), axis=0)
    scale = 1.0 + np.max(np.abs(coefficients), axis=0)
    if np.any(spread > CONSTANT_RTOL * scale):
        return None
    return [sp.nsimplify(float(c), rational=True, tolerance=1e-10) for c in coefficients[0]]


def express_in_basis(v: FieldLike, basis: Sequence[FieldLike],
                     symbols: Sequence[sp.Symbol]) -> list[sp.Expr] | None:
    """Coefficients ``c`` (functions of x) with ``v = sum_i c_i basis_i`` identically, or None.

    This is the span over functions used by the thesis' multiplication tables (§3.5, e.g.
    (3.82)): at each state ``v(x)`` must be a linear combination of the ``basis_i(x)``. The
    basis fields must be linearly independent at generic states (``ValueError`` otherwise).
    Constant coefficients are found numerically, rounded to rationals and verified
    symbolically; otherwise a square subsystem of the generic rows is solved symbolically.
    Callers that need structure constants check ``c`` for constancy.
    """
    syms = symbol_tuple(symbols)
    n = len(syms)
    target = as_field(v, n)
    cols = field_tuple(basis, n)
    k = len(cols)
    if k == 0:
        return None if not is_zero_field(target, syms) else []
    if k > n:
        raise ValueError(f"{k} basis fields in R^{n} cannot be linearly independent")
    B = sp.ImmutableMatrix(sp.Matrix.hstack(*cols))
    exprs = tuple(B) + tuple(target)  # row-major B entries, then v
    points = probe_points(n)
    values = evaluate_at_probes(exprs, syms, points)
    good = np.all(np.isfinite(values), axis=1)
    if not np.any(good):
        raise ValueError("basis or field is undefined at every probe point")
    mats = values[good, : n * k].reshape(-1, n, k)
    rhs = values[good, n * k:]
    coefficients = []
    best_point, best_cond = None, np.inf
    for p, (M, b) in enumerate(zip(mats, rhs)):
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-10 * max(sv[0], 1.0):
            continue  # basis degenerate at this probe: no information
        c, *_ = np.linalg.lstsq(M, b, rcond=None)
        if np.max(np.abs(M @ c - b)) > 1e-8 * (1.0 + np.max(np.abs(b))):
            return None
        coefficients.append(c)
        cond = sv[0] / sv[-1]
        if cond < best_cond:
            best_point, best_cond = p, cond
    if not coefficients:
        raise ValueError("the basis fields are linearly dependent (at every probe point)")

    constants = _constant_candidates(np.array(coefficients))
    if constants is not None:
        residual = target - sum((c * b for c, b in zip(constants, cols)), sp.zeros(n, 1))
        if is_zero_field(residual, syms):
            return constants

    # Symbolic solve on k rows that are independent at the best-conditioned probe.
    M = mats[best_point]
    _, _, pivots = scipy.linalg.qr(M.T, pivoting=True)
    rows = sorted(pivots[:k])
    Msym = sp.Matrix(B.extract(rows, list(range(k))))
    rhs_sym = sp.Matrix(target.extract(rows, [0]))
    solution = Msym.LUsolve(rhs_sym)
    coeffs = [tidy(c) for c in solution]
    residual = target - sum((c * b for c, b in zip(coeffs, cols)), sp.zeros(n, 1))
    if not is_zero_field(residual, syms):
        raise ArithmeticError(
            "symbolic solve of the basis coordinates failed verification; the numeric "
            "coordinates exist, so this is a simplification failure"
        )
    return coeffs


@dataclass(frozen=True)
class MultiplicationTable:
    """``[b_i, b_j] = sum_k c_ijk b_k`` for a list of fields (thesis tables (3.82), (3.117)...).

    ``entries[(i, j)]`` (1-based, ``i < j``, as the thesis numbers ``g_i``) is the coefficient
    tuple of ``[b_i, b_j]`` in the basis, or None when the bracket leaves the span.
    ``table[i, j]`` also answers ``i >= j`` by antisymmetry.
    """

    size: int
    entries: Mapping[tuple[int, int], tuple[sp.Expr, ...] | None] = field(repr=False)

    def __getitem__(self, key: tuple[int, int]) -> tuple[sp.Expr, ...] | None:
        i, j = key
        if not (1 <= i <= self.size and 1 <= j <= self.size):
            raise KeyError(f"indices must be in 1..{self.size}, got {key}")
        if i == j:
            return (sp.Integer(0),) * self.size
        if i < j:
            return self.entries[(i, j)]
        c = self.entries[(j, i)]
        return None if c is None else tuple(-e for e in c)

    @property
    def closed(self) -> bool:
        """Every bracket of two basis fields lies in their span (over functions)."""
        return all(c is not None for c in self.entries.values())

    @property
    def constant(self) -> bool:
        """Closed with constant structure constants: a finite-dimensional Lie algebra."""
        return self.closed and all(
            not e.free_symbols for c in self.entries.values() for e in c  # type: ignore[union-attr]
        )

    def lines(self, names: Sequence[str] | None = None) -> list[str]:
        """The table as text, one bracket a line: ``[g1,g3] = -g2``."""
        names = list(names) if names is not None else [f"g{k + 1}" for k in range(self.size)]
        out = []
        for (i, j), c in self.entries.items():
            lhs = f"[{names[i - 1]},{names[j - 1]}]"
            if c is None:
                out.append(f"{lhs} not in the span")
                continue
            terms = [(e, names[k]) for k, e in enumerate(c) if e != 0]
            rhs = " + ".join(
                name if e == 1 else f"-{name}" if e == -1 else f"({sp.sstr(e)}) {name}"
                for e, name in terms
            ).replace("+ -", "- ")
            out.append(f"{lhs} = {rhs or '0'}")
        return out


def multiplication_table(basis: Sequence[FieldLike],
                         symbols: Sequence[sp.Symbol]) -> MultiplicationTable:
    """The brackets ``[b_i, b_j]`` (``i < j``) in ``basis`` (see :func:`express_in_basis`)."""
    syms = symbol_tuple(symbols)
    cols = field_tuple(basis, len(syms))
    entries: dict[tuple[int, int], tuple[sp.Expr, ...] | None] = {}
    for i in range(len(cols)):
        for j in range(i + 1, len(cols)):
            c = express_in_basis(cached_bracket(cols[i], cols[j], syms), cols, syms)
            entries[(i + 1, j + 1)] = None if c is None else tuple(c)
    return MultiplicationTable(len(cols), entries)
