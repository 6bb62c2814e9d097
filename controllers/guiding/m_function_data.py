"""The data of the §3.7 m-function strategy (thesis §3.7): directions, guiding functions, pairs.

What :class:`~controllers.guiding.m_function.MFunctionStrategy` needs for one system, declared
per example in ``m_function_examples``
(docs/thesis/guiding_functions.md#per-example-data-m-functions): the directions (real input
fields, or virtual directions along brackets realised by :mod:`~controllers.guiding.motions`),
the guiding functions paired with them, and the Step-2 pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from controllers.guiding.motions import FourSegment, Sinusoid

__all__ = ["Direction", "GuidingFunction", "MFunctionData", "Pair"]


@dataclass(frozen=True)
class Direction:
    """A direction of the (extended) system.

    Attributes:
        name: e.g. ``"g1"`` or ``"[g2,g3]"`` (a bracket word of the real fields).
        input: 0-based real input index (unit control), or ``None`` for a virtual direction.
        motion: for a virtual direction, the full-size :class:`Sinusoid` or
            :class:`FourSegment` that realises it on the real inputs.
        limit: largest excursion ``|lambda - lambda(p)|`` allowed in Step 2b (domain limits
            such as steering angles); ``None``: only ``alpha`` bounds it.
    """

    name: str
    input: int | None = None
    motion: Sinusoid | FourSegment | None = None
    limit: float | None = None

    def __post_init__(self) -> None:
        if (self.input is None) == (self.motion is None):
            raise ValueError(f"direction {self.name}: give exactly one of input / motion")


@dataclass(frozen=True)
class GuidingFunction:
    """``V = sum_c (lambda_c)^2 / 2`` over its components, paired with one direction.

    The first component is the one its direction moves (Step 2b/2d bookkeeping). A function
    left out of :attr:`MFunctionData.order` is not swept in e1 (a coordinate that another
    function also contains, e.g. the fire truck's cab heading,
    docs/thesis/guiding_functions.md#per-example-data-m-functions).
    """

    name: str
    direction: int
    components: tuple[sp.Expr, ...]


@dataclass(frozen=True)
class Pair:
    """A Step-2 choice: move ``functions[moved]``'s direction, then ``functions[target]``'s.

    Attributes:
        moved, target: function indices (``k`` and ``j`` of correction G18).
        mu: the coordinate of ``lambda_j`` that only the bracket moves (dead-beat 2c).
        test: Step-2b exit test (zero ends 2b); ``None``: ``L_[d_k, d_j] V_j`` (true fields).
        score: expression whose ``|value at p|`` ranks the pairs; ``None``: the test.
        use_test: whether the test ends 2b (otherwise only ``alpha`` / the limit do).
        together: functions whose (real) directions move with ``+1`` at the same time in
            2b and are restored in 2d (the set ``J`` of thesis §3.7 Step 2b).
        gain: bounds the 2b excursion by ``gain * |mu(p)|`` (as the car's Subalgorithm 2
            scales its manoeuvre by ``|y_p|``, correction G4), so that the higher-order side
            effects of a virtual motion shrink with the error.
        excursion_sign: 2b moves with the sign of this expression at ``p`` instead of
            ``+1`` (where only one side lets 2c reach ``mu = 0``, e.g. the trailer).
    """

    moved: int
    target: int
    mu: sp.Expr
    test: sp.Expr | None = None
    score: sp.Expr | None = None
    use_test: bool = True
    together: tuple[int, ...] = ()  # further real-direction functions moved with +1 in 2b
    gain: float | None = None  # 2b excursion at most gain * |mu(p)| (None: no such bound)
    excursion_sign: sp.Expr | None = None  # 2b moves with sign of this at p (None: +1)
    compensate: bool = True  # after a virtual 2b, aim 2c at mu's change in 2b (see 2b -> 2c)


@dataclass(frozen=True)
class MFunctionData:
    """Everything the strategy needs for one system (docs/thesis/models.md and
    docs/thesis/guiding_functions.md#per-example-data-m-functions)."""

    system: str
    directions: tuple[Direction, ...]
    functions: tuple[GuidingFunction, ...]
    pairs: tuple[Pair, ...]
    order: tuple[int, ...]
    selection: str = "max"  # "max" (correction G18) or "priority" (first pair with mu != 0)
    cleanup: tuple[int, ...] = ()  # re-zeroed after every virtual period (protocol item 4)
    step1: str = "sequential"  # e1 one direction at a time, or "simultaneous" with latching
    # The sequential e1 ends a real direction's move once |L_{d_i} V_i| <= max(tol, this * V).
    # Where the L_{d_i} V_i are coupled (moving x_i re-opens the others), an exact sweep is a
    # Gauss-Seidel iteration that reaches its fixed point only in the limit, through ever
    # shorter moves; a tolerance that shrinks with V (quadratically in the error) stops it
    # after a few sweeps and leaves a residual the next cycle's Step 1 removes.
    step1_relative_tol: float = 0.0
    # The coordinate whose zero is where the direct group's lambda_A are privileged
    # coordinates (their brackets' fields near the identity); away from it a bracket period's
    # effect on lambda_A scales with it (the trailer's x4 - x1 x3 with x1), see
    # MFunctionStrategy's bracket_reach. None: no such coordinate is declared.
    reach: sp.Expr | None = None
    section: str = ""
    note: str = ""
