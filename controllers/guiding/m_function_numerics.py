"""The compiled numerics of the §3.7 m-function strategy (thesis §3.7).

The guiding functions ``V_i``, their components ``lambda_i``, the Lie derivatives
``L_{d_i} V_i`` along their directions and, per Step-2 pair, the bracket test, the score,
``mu`` and ``L_{d_j} mu``, lambdified once per (system, data) from the true fields (correction
G17), and the stateful bracket motions of one controller, re-timed into its input bounds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import sympy as sp

from controllers.guiding.m_function_data import Direction, MFunctionData
from controllers.guiding.motions import BracketMotion, Sinusoid
from controllers.guiding.primitives import InputBounds
from controllers.lie import bracket, iterated_bracket
from envs.drift_free import DriftFreeSystem

__all__ = ["Compiled", "compile_numerics"]


def _grad_dot(expr: sp.Expr, vf: sp.Matrix, symbols: Sequence[sp.Symbol]) -> sp.Expr:
    return sum((sp.diff(expr, s) * c for s, c in zip(symbols, vf)), sp.Integer(0))


def _fn(expr: sp.Expr, symbols: Sequence[sp.Symbol]) -> Callable[[np.ndarray], float]:
    f = sp.lambdify(symbols, expr, modules="math")
    return lambda x: float(f(*x))


def _direction_field(system: DriftFreeSystem, d: Direction) -> sp.Matrix:
    if d.input is not None:
        return sp.Matrix(system.fields[d.input])
    return sp.Matrix(iterated_bracket(system.fields, d.name, system.symbols))


def _fns(exprs: Sequence[sp.Expr],
         symbols: Sequence[sp.Symbol]) -> Callable[[Sequence[float]], list[float]]:
    """All of ``exprs`` in one call: the code of each is the one :func:`_fn` prints for it."""
    f = sp.lambdify(symbols, list(exprs), modules="math")
    return lambda x: list(map(float, f(*x)))


@dataclass
class Compiled:
    V: list[Callable]
    V_all: Callable  # [V_1(x), ..., V_m(x)] in one call
    lam: list[list[Callable]]
    LV: list[Callable]  # L_{d_i} V_i
    pair_test: list[Callable]
    pair_score: list[Callable]
    pair_mu: list[Callable]
    pair_Lmu: list[Callable]  # L_{d_j} mu
    pair_sign: list[Callable | None]
    motions: dict[int, BracketMotion]


@functools.lru_cache(maxsize=64)
def _compile_functions(system: DriftFreeSystem, data: MFunctionData) -> tuple:
    """The stateless numeric functions of (system, data), built once (sympy is slow)."""
    X = system.symbols
    fields = [_direction_field(system, d) for d in data.directions]
    V_exprs = [sum((c**2 for c in f.components), sp.Integer(0)) / 2 for f in data.functions]
    comp = Compiled(
        V=[_fn(e, X) for e in V_exprs],
        V_all=_fns(V_exprs, X),
        lam=[[_fn(c, X) for c in f.components] for f in data.functions],
        LV=[_fn(_grad_dot(e, fields[f.direction], X), X)
            for e, f in zip(V_exprs, data.functions)],
        pair_test=[], pair_score=[], pair_mu=[], pair_Lmu=[], pair_sign=[], motions={},
    )
    for p in data.pairs:
        dk = fields[data.functions[p.moved].direction]
        dj = fields[data.functions[p.target].direction]
        for extra in p.together:
            dk = dk + fields[data.functions[extra].direction]
        if p.test is None:
            test = _grad_dot(V_exprs[p.target], sp.Matrix(bracket(dk, dj, X)), X)
        else:
            test = p.test
        comp.pair_test.append(_fn(test, X))
        comp.pair_score.append(_fn(test if p.score is None else p.score, X))
        comp.pair_mu.append(_fn(p.mu, X))
        comp.pair_Lmu.append(_fn(_grad_dot(p.mu, dj, X), X))
        comp.pair_sign.append(None if p.excursion_sign is None else _fn(p.excursion_sign, X))
    return (comp.V, comp.V_all, comp.lam, comp.LV, comp.pair_test, comp.pair_score, comp.pair_mu,
            comp.pair_Lmu, comp.pair_sign)


def compile_numerics(system: DriftFreeSystem, data: MFunctionData,
                     bounds: InputBounds | None, progress_margin: float = 0.0) -> Compiled:
    """Numeric functions (cached) and fresh, stateful bracket motions for one controller."""
    comp = Compiled(*_compile_functions(system, data), motions={})
    for i, d in enumerate(data.directions):
        if d.motion is not None:
            motion = d.motion
            if bounds is not None:
                peak = np.zeros(system.m)
                if isinstance(motion, Sinusoid):
                    peak[motion.a_input], peak[motion.b_input] = abs(motion.a), abs(motion.b)
                else:
                    peak[motion.a_input] = peak[motion.b_input] = motion.amplitude
                s = bounds.factor(peak)
                if s < 1.0:
                    # Re-time, do not shrink: the bound must leave the path of one period
                    # (its bracket displacement) unchanged, as it does for unit inputs.
                    # Shrinking the amplitudes alone cut a sinusoid's displacement by
                    # s^(k+1) (s^2 for four segments) and left the input rates as they were.
                    motion = motion.retimed(s)
            comp.motions[i] = BracketMotion(system, motion, progress_margin=progress_margin)
    return comp
