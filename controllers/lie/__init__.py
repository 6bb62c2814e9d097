"""Lie brackets, rank condition, multiplication tables and nilpotency of drift-free systems.

The controllers of Rehman (1997) stand on a few Lie-algebraic facts about the vector fields of
``x' = sum_i g_i(x) u_i``: which brackets the rank condition needs (thesis §1.2, Appendix A),
how brackets of the chosen fields re-express in them (the multiplication tables of Ch.3-4), and
whether the algebra is nilpotent (hypothesis H2 of Ch.4 §4.2, under which the log-coordinate
equations are exact). This module computes them symbolically with sympy.

Conventions (thesis Appendix A, ``docs/thesis/README.md``):

* a vector field is an ``(n, 1)`` sympy column over the state ``symbols``;
* ``[f, g] = (dg/dx) f - (df/dx) g`` and ``L_f h = dh . f``, so that
  ``L_[f,g] h = L_f L_g h - L_g L_f h``;
* a bracket *word* names a bracket of the generators ``g1..gm`` (1-based), e.g.
  ``"[g1,[g1,g2]]"``; its *length* is the number of generators in it;
* the *nilpotency depth* of a set of generators is the smallest ``d`` such that every bracket
  of length ``d + 2`` vanishes (Brockett's integrator: depth 1, since ``[g1,g2] != 0`` but all
  brackets of three generators vanish; this is the convention of the summary of
  ``docs/thesis/models.md``).
  The *step* of Chapter 4 (the thesis' "order k": largest length of a
  nonzero bracket) is ``depth + 1``; see :func:`nilpotency_step`.

All symbolic results are immutable sympy matrices, so they may be cached and shared. Whether
an expression vanishes is decided by evaluating it at a fixed set of random probe points: a
value that is not rounding noise proves it nonzero, and an analytic expression whose terms
cancel to rounding at every probe is treated as identically zero (simplification alone misses
trigonometric identities, and is far slower).
"""

from controllers.lie.algebra import (
    FieldLike,
    as_field,
    bracket,
    fields_equal,
    is_nilpotent,
    is_zero_field,
    iterated_bracket,
    lie_derivative,
    nilpotency_depth,
    nilpotency_step,
    parse_word,
    tidy,
    tidy_field,
    word_length,
)
from controllers.lie.numerics import (
    MultiplicationTable,
    RankConditionResult,
    express_in_basis,
    field_matrix_function,
    lambdify_field,
    lambdify_projection,
    dot,
    dot_function,
    multiplication_table,
    rank_at,
    rank_condition,
    singular_values_at,
)

__all__ = [
    "FieldLike",
    "as_field",
    "tidy",
    "tidy_field",
    "is_zero_field",
    "fields_equal",
    "bracket",
    "lie_derivative",
    "parse_word",
    "word_length",
    "iterated_bracket",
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
    "is_nilpotent",
    "nilpotency_depth",
    "nilpotency_step",
]
