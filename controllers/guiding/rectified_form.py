"""The Chapter 2 strategy for systems in rectified form (thesis §2.2-§2.4).

:class:`RectifiedFormStrategy` is the algorithm of thesis §2.3 (Steps 1, 2a-2d with ``alpha``,
Theorem 2.1) on ``x' = sum_{i<=n-2} e_i u_i + g_{n-1}(x) u_{n-1}`` with
``g_{n-1} = (0, ..., 0, h1(x), h2(x))`` (form (2.5)), written in the step machinery of
``controllers.guiding.steps``; the unicycle is its realisation of §2.4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np
import sympy as sp

from controllers import lie
from controllers.guiding.primitives import sign
from controllers.guiding.steps import Guard, GuardedStep, Practicalities, StepStrategy
from envs.control import ControllerFailure
from envs.drift_free import DriftFreeSystem

__all__ = ["RectifiedForm", "RectifiedFormStrategy"]


@dataclass(frozen=True)
class RectifiedForm:
    """The data of form (2.5) the algorithm needs, as numeric functions of the state.

    Attributes:
        n: state dimension (``m = n - 1`` inputs).
        last_field: ``g_{n-1}(x)`` (only its last two components are nonzero).
        brackets: ``[g_i, g_{n-1}](x)`` for ``i = 1..n-2`` (eq. (2.23)).
        last_rate: ``x^T g_{n-1}(x)`` (the rate of V along ``g_{n-1}``) as one float.
        bracket_rates: ``x^T [g_i, g_{n-1}](x)`` for ``i = 1..n-2`` as floats.
    """

    n: int
    last_field: Callable[[np.ndarray], np.ndarray]
    brackets: tuple[Callable[[np.ndarray], np.ndarray], ...]
    last_rate: Callable[[Sequence[float]], float]
    bracket_rates: tuple[Callable[[Sequence[float]], float], ...]

    @classmethod
    def of(cls, system: DriftFreeSystem) -> "RectifiedForm":
        """Check that ``system`` is in rectified form (2.5) and build its functions.

        Raises ``ValueError`` saying which field breaks the form.
        """
        n, m = system.n, system.m
        if m != n - 1:
            raise ValueError(
                f"{system.name}: the rectified form (2.5) needs m = n - 1 inputs, got n = {n}, m = {m}"
            )
        sym = system.symbols
        for i in range(n - 2):
            unit = sp.zeros(n, 1)
            unit[i] = 1
            if not lie.fields_equal(system.fields[i], unit, sym):
                raise ValueError(
                    f"{system.name}: not in rectified form (2.5): g{i + 1} is not the unit vector e{i + 1}"
                )
        last = system.fields[n - 2]
        if any(not lie.is_zero_field(sp.Matrix([last[k]]), sym) for k in range(n - 2)):
            raise ValueError(
                f"{system.name}: not in rectified form (2.5): g{n - 1} must vanish in its first "
                f"{n - 2} components"
            )
        bracket_fields = [lie.bracket(system.fields[i], last, sym) for i in range(n - 2)]
        return cls(n=n, last_field=lie.lambdify_field(last, sym),
                   brackets=tuple(lie.lambdify_field(b, sym) for b in bracket_fields),
                   last_rate=lie.lambdify_projection(last, sym),
                   bracket_rates=tuple(lie.lambdify_projection(b, sym) for b in bracket_fields))


class RectifiedFormStrategy(StepStrategy):
    """The Chapter 2 guiding-functions strategy for form (2.5) (thesis §2.3, Theorem 2.1).

    Guiding functions (2.6)-(2.8): ``V_i = x_i^2/2`` (i <= n-2), ``V_{n-1} = (x_{n-1}^2 +
    x_n^2)/2``, ``V = |x|^2/2``; impasse set (2.26) ``T = {x_i = 0, x^T g_{n-1}(x) = 0}``.

    - Step 1: ``u_i = -sign(x_i)``, ``u_{n-1} = -sign(x^T g_{n-1})`` all at once, latched,
      repeated until ``x`` is in T.
    - Step 2 at the entry point ``p``: stop if ``V(p) <= eps``; 2a picks
      ``i = argmax |p^T [g_i, g_{n-1}](p)|``; 2b ``u_i = +1`` until ``x^T [g_i, g_{n-1}] = 0``
      or ``V = alpha V(p)``; 2c ``u_{n-1} = -sign(x^T g_{n-1})`` until ``x^T g_{n-1} = 0``;
      2d ``u_i = -sign(x_i)`` until ``x_i = 0``; then back to Step 1 (correction G2: a no-op
      when already in T, and the cure when 2d or a disturbance left T).

    Args:
        system: a catalogued system in rectified form (``unicycle``), or any
            :class:`DriftFreeSystem` in that form (e.g. the car's extension (2.84)).
        alpha: ``> 1``; the excursion bound of Step 2b.
        practical: the shared practicalities.
    """

    def __init__(self, system: DriftFreeSystem, alpha: float = 10.0,
                 practical: Practicalities | None = None) -> None:
        if not (alpha > 1 and math.isfinite(alpha)):
            raise ValueError(f"alpha must be a finite number > 1 (thesis §2.3), got {alpha!r}")
        super().__init__(system, practical or Practicalities())
        self.alpha = float(alpha)
        self.form = RectifiedForm.of(system)
        self.n = system.n
        self._last_rate = self.form.last_rate
        self._dot = lie.dot_function(self.n)
        self._values = _guiding_values_function(self.n, self._dot)

    # -- the functions of §2.2 -----------------------------------------------------------
    def guiding_values(self, x: np.ndarray | Sequence[float]) -> dict[str, float]:
        """(2.6)-(2.8): ``V_i = x_i^2/2`` (i <= n-2), ``V_{n-1} = (x_{n-1}^2 + x_n^2)/2``,
        ``V = |x|^2/2``."""
        return self._values(x.tolist() if isinstance(x, np.ndarray) else x)

    def V(self, x: np.ndarray | Sequence[float]) -> float:
        """``V = |x|^2 / 2`` (2.8) alone (the value of :meth:`guiding_values`' ``V``)."""
        return 0.5 * self._dot(x, x)

    def drive_rate(self, x: np.ndarray | Sequence[float]) -> float:
        """``L_{g_{n-1}} V = x^T g_{n-1}(x)``."""
        return self._last_rate(x)

    def bracket_rate(self, i: int, x: np.ndarray | Sequence[float]) -> float:
        """``x^T [g_i, g_{n-1}](x)``: the rate of ``x^T g_{n-1}`` per unit ``u_i`` (2.23)."""
        return self.form.bracket_rates[i](x)

    def in_impasse_set(self, x: np.ndarray) -> bool:
        tol = self.practical.impasse_tol
        return bool(np.all(np.abs(x[: self.n - 2]) <= tol) and abs(self.drive_rate(x)) <= tol)

    def _unit(self, k: int, value: float) -> np.ndarray:
        u = np.zeros(self.system.m)
        u[k] = value
        return u

    # -- the algorithm -----------------------------------------------------------------------
    def _program(self, x: np.ndarray) -> Iterator[GuardedStep]:
        n, m = self.n, self.system.m
        tol = self.practical.switch_tol
        while True:
            # Step 1: every control towards its own surface, each latched at its first zero.
            while not self.in_impasse_set(x):
                self._count_step1_pass(x)
                u = np.zeros(m)
                latches = []
                for i in range(n - 2):
                    if abs(x[i]) > tol:
                        u[i] = -sign(x[i])
                        latches.append((i, _coordinate(i)))
                if abs(self.drive_rate(x)) > tol:
                    u[m - 1] = -sign(self.drive_rate(x))
                    latches.append((m - 1, self._last_rate))  # drive_rate, one call less
                x = yield GuardedStep("1", u, latches=latches)
            # (V(p) <= eps, "stop if p = 0", is tested by the driver before every step.)
            p = np.array(x, copy=True)
            self._begin_cycle(p)
            # 2a: the direction whose motion changes x^T g_{n-1} fastest (positive by A1).
            rates = [abs(self.bracket_rate(i, p)) for i in range(n - 2)]
            i = int(np.argmax(rates))
            if rates[i] <= tol:
                raise ControllerFailure(
                    f"{self.system.name}: all x^T[g_i, g_(n-1)] vanish at {p.tolist()} in T: the "
                    f"rank condition A1 fails there (thesis (2.2))"
                )
            others = [k for k in range(n) if k != i]
            V_alpha = self.alpha * self.V(p)
            # Relative form of V = alpha V(p): an absolute switch tolerance would end 2b at
            # once near the set point.
            alpha_guard = lambda z, V=self.V: 1.0 - V(z) / V_alpha
            info = {"index": float(i + 1), "V_entry": self.V(p)}
            # 2b: raise x_i until x^T g_{n-1} is extremal or V reaches alpha V(p).
            x = yield GuardedStep(
                "2b", self._unit(i, 1.0),
                exits=[self.form.bracket_rates[i], alpha_guard],  # bracket_rate(i, .)
                frozen=others, info=info,
            )
            # 2c: drive V_{n-1} down along g_{n-1} (skipped if x^T g_{n-1} is already 0).
            s = self.drive_rate(x)
            if abs(s) > tol:
                x = yield GuardedStep("2c", self._unit(m - 1, -sign(s)), exits=[self._last_rate],
                                      frozen=list(range(n - 2)), info=info)
            # 2d: bring x_i back to zero.
            if abs(x[i]) > tol:
                x = yield GuardedStep("2d", self._unit(i, -sign(x[i])), exits=[_coordinate(i)],
                                      frozen=others, info=info)


def _guiding_values_function(n: int, dot: Callable[[Sequence[float], Sequence[float]], float]
                             ) -> Callable[[Sequence[float]], dict[str, float]]:
    """``x -> {"V1": x_1^2/2, ..., "V{n-1}": (x_{n-1}^2 + x_n^2)/2, "V": dot(x, x)/2}`` (the
    functions (2.6)-(2.8) of a state given as floats) as one generated dict display."""
    items = [f"'V{i + 1}': 0.5 * x[{i}] ** 2" for i in range(n - 2)]
    items.append(f"'V{n - 1}': 0.5 * (x[{n - 2}] ** 2 + x[{n - 1}] ** 2)")
    items.append("'V': 0.5 * _dot(x, x)")
    namespace = {"_dot": dot}
    exec(compile(f"def guiding_values(x):\n    return {{{', '.join(items)}}}\n",
                 f"<guiding functions (2.6)-(2.8), n = {n}>", "exec"), namespace)
    return namespace["guiding_values"]


def _coordinate(i: int) -> Guard:
    return lambda z: float(z[i])
