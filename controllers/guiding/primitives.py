"""Primitives every guiding-functions strategy shares (thesis Chapters 2-3;
docs/thesis/guiding_functions.md#common-primitives).

The sign functions of the thesis, the relay with hysteresis ``sign_rho`` (Fig. 3.1), and the
input bounds a real vehicle needs: a strategy *scales* its whole input vector into the bounds
(direction kept, so the path is the same and only re-timed), never clips a component silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


def sign(z: float) -> float:
    """``sign(z)``: +1, -1, and ``sign(0) = 0``."""
    return 1.0 if z > 0 else (-1.0 if z < 0 else 0.0)


def sign_plus(z: float) -> float:
    """``sign+(z)``: +1 for ``z >= 0``, -1 for ``z < 0`` — never 0.

    The printed definition leaves ``z = 0`` open; the worked examples need a nonzero value
    there (correction G1), so +1 is adopted.
    """
    return 1.0 if z >= 0 else -1.0


class SignRho:
    """Relay with hysteresis of width ``2 rho`` (thesis Fig. 3.1).

    It has a memory ``s in {-1, 0, +1}``: initialised to ``sign(z)`` at the first call (or at
    :meth:`reset`); afterwards ``s = +1`` when ``z > rho``, ``s = -1`` when ``z < -rho``, else
    ``s`` is kept. With ``rho = 0`` it is ``sign`` (apart from keeping its value at ``z = 0``
    once it has one).
    """

    def __init__(self, rho: float = 0.0) -> None:
        if not rho >= 0.0:
            raise ValueError(f"sign_rho needs rho >= 0, got {rho!r}")
        self.rho = float(rho)
        self.state: float | None = None

    def reset(self) -> None:
        self.state = None

    def __call__(self, z: float) -> float:
        if self.state is None:
            self.state = sign(z)
        elif z > self.rho:
            self.state = 1.0
        elif z < -self.rho:
            self.state = -1.0
        return self.state


@dataclass(frozen=True)
class InputBounds:
    """Largest magnitude of each input (e.g. maximum speed, maximum steering rate).

    ``scale(u)`` returns ``u * s`` with the largest ``s <= 1`` that keeps every component
    within its bound, and ``s``; the direction of ``u`` — hence the geometric path of a
    piecewise-constant strategy — is unchanged, only its timing.
    """

    limits: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "_factor", _factor_function(self.limits))

    def __reduce__(self):
        return (type(self), (self.limits,))

    @classmethod
    def of(cls, limits: Sequence[float] | float | None, m: int) -> "InputBounds | None":
        """Bounds from a scalar (all inputs), a sequence of length m, or None (no bounds)."""
        if limits is None:
            return None
        arr = np.broadcast_to(np.asarray(limits, dtype=float), (m,))
        if not np.all(arr > 0) or not np.all(np.isfinite(arr)):
            raise ValueError(f"input bounds must be positive and finite, got {limits!r}")
        return cls(tuple(float(v) for v in arr))

    def factor(self, u: np.ndarray | Sequence[float]) -> float:
        """The scaling factor ``s in (0, 1]`` that brings ``u`` within the bounds."""
        return self._factor(u.tolist() if isinstance(u, np.ndarray) else u)

    def scale(self, u: np.ndarray) -> tuple[np.ndarray, float]:
        s = self.factor(u)
        return np.asarray(u, dtype=float) * s, s


def _factor_function(limits: tuple[float, ...]) -> Callable[[Sequence[float]], float]:
    """``u -> 1 / max_i(|u_i| / limit_i)`` if that maximum exceeds 1, else 1, in plain floats
    as one generated function of the limits: the ratios, then their maximum as Python's
    ``max`` takes it (the first of equal ones); a NaN ratio gives NaN, as numpy's max does."""
    n = len(limits)
    ratios = "".join(f"    r{i} = abs(u[{i}]) / {float(limit)!r}\n" for i, limit in enumerate(limits))
    nan = " or ".join(f"r{i} != r{i}" for i in range(n))
    largest = "".join(f"    if r{i} > r:\n        r = r{i}\n" for i in range(1, n))
    source = (f"def _factor(u):\n{ratios}    if {nan}:\n        return _NAN\n    r = r0\n"
              f"{largest}    return 1.0 if r <= 1.0 else 1.0 / r\n")
    namespace = {"_NAN": math.nan}
    exec(compile(source, f"<input bounds {limits}>", "exec"), namespace)
    return namespace["_factor"]
