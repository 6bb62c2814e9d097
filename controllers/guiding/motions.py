"""Lie-bracket motions on the real inputs (thesis (2.80), (3.104), Appendix A;
docs/thesis/guiding_functions.md#lie-bracket-motions).

A strategy built on an *extended* system (virtual inputs along brackets, thesis §2.5, §3.6,
§3.7.4) must realise every "move along the bracket field" on the real inputs. Two producers of
:class:`envs.control.Command` are provided:

* :class:`FourSegment` — the switching sequence of thesis eq. (2.80) / Appendix A:
  ``(u_a, u_b) = (1, 0), (0, 1), (-1, 0), (0, -1)``, each for ``delta`` seconds, net
  ``x(4 delta) = x(0) + delta^2 [g_a, g_b](x(0)) + O(delta^3)`` (thesis (2.80));
* :class:`Sinusoid` — sinusoidal steering, thesis eq. (3.104): ``u_a = a sin(2 pi t/T)``,
  ``u_b = b cos(2 pi k t/T)`` for one period, net
  ``Delta x = (-1)^k a^k b T^(k+1) / (k! (4 pi)^k) ad^k_{g_a} g_b`` (thesis (3.104); exact on the
  chained form, leading order in general).

and the protocol of docs/thesis/guiding_functions.md#realising-a-virtual-motion that drives a
scalar quantity to a target with whole periods:
:class:`BracketMotion` (sign choice, amplitude scaling of the last period against the target,
whole periods only, halving of the amplitude when a period moves the quantity the wrong way).

Times are absolute: a motion is anchored at its start time ``t0`` and every command it emits
ends exactly at a segment/period boundary (``until``), so the ideal-model simulator calls back
at those instants; the physics backend, which calls every tick, gets the command of the piece
that contains ``t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np
import sympy as sp

from controllers.lie import bracket, lambdify_field
from envs.control import Command, ControllerFailure
from envs.drift_free import DriftFreeSystem

__all__ = [
    "sinusoid_coefficient",
    "ad_field",
    "Sinusoid",
    "FourSegment",
    "BracketMotion",
    "MotionPeriod",
]


# ----------------------------------------------------------------------------------------
# Brackets
# ----------------------------------------------------------------------------------------


def ad_field(fields: Sequence[sp.Matrix], symbols: Sequence[sp.Symbol], a_input: int,
             b_input: int, k: int) -> sp.Matrix:
    """The field ``ad^k_{g_a} g_b = [g_a, [g_a, ... [g_a, g_b]]]`` (k nested ``g_a``).

    ``a_input``, ``b_input`` are 0-based input indices into ``fields``.
    """
    if k < 1:
        raise ValueError(f"bracket depth k must be >= 1, got {k}")
    out = sp.ImmutableMatrix(fields[b_input])
    for _ in range(k):
        out = bracket(fields[a_input], out, symbols)
    return out


def sinusoid_coefficient(k: int, a: float, b: float, T: float) -> float:
    """Per-period coefficient of ``ad^k_{g_a} g_b`` under (3.104):
    ``(-1)^k a^k b T^(k+1) / (k! (4 pi)^k)``."""
    if k < 1:
        raise ValueError(f"bracket depth k must be >= 1, got {k}")
    if not T > 0:
        raise ValueError(f"period T must be positive, got {T!r}")
    return (-1) ** k * a**k * b * T ** (k + 1) / (math.factorial(k) * (4 * math.pi) ** k)


# ----------------------------------------------------------------------------------------
# Producers of commands
# ----------------------------------------------------------------------------------------


def _check_input_pair(m: int, a_input: int, b_input: int) -> None:
    """The two inputs of a bracket motion: distinct indices in ``0..m-1``."""
    for name, idx in (("a_input", a_input), ("b_input", b_input)):
        if not 0 <= idx < m:
            raise ValueError(f"{name} must be an input index in 0..{m - 1}, got {idx}")
    if a_input == b_input:
        raise ValueError("a_input and b_input must differ")


@dataclass(frozen=True)
class Sinusoid:
    """One period of sinusoidal steering along ``ad^k_{g_a} g_b`` (thesis (3.104)).

    ``u_a = a sin(2 pi (t - t0)/T)``, ``u_b = b cos(2 pi k (t - t0)/T)``, all other inputs 0,
    for ``t0 <= t < t0 + T``. The field that appears k times in the bracket carries the base
    frequency. Indices are 0-based.
    """

    m: int
    a_input: int
    b_input: int
    k: int = 1
    a: float = 1.0
    b: float = 1.0
    T: float = 1.0

    def __post_init__(self) -> None:
        _check_input_pair(self.m, self.a_input, self.b_input)
        if self.k < 1 or not self.T > 0:
            raise ValueError(f"need k >= 1 and T > 0, got k={self.k}, T={self.T}")

    @property
    def coefficient(self) -> float:
        """Leading-order displacement per period along ``ad^k_{g_a} g_b`` (thesis (3.104))."""
        return sinusoid_coefficient(self.k, self.a, self.b, self.T)

    @property
    def duration(self) -> float:
        return self.T

    def law(self, t0: float) -> "SinusoidLaw":
        """The input ``u(t)`` of the period that starts at absolute time ``t0``."""
        return SinusoidLaw(self, t0)

    def scaled(self, factor: float) -> "Sinusoid":
        """Both amplitudes times ``factor``: the coefficient scales by ``factor^(k+1)``."""
        return replace(self, a=self.a * factor, b=self.b * factor)

    def retimed(self, factor: float) -> "Sinusoid":
        """Amplitudes times ``factor`` and period divided by it: ``u(t) -> factor u(factor t)``.

        On a drift-free system this is a re-timing of the same path (thesis Remark 2.3), so the
        per-period displacement (3.104) is unchanged while the input peaks scale by ``factor``
        and the input rates (the accelerations a torque-limited vehicle must produce) by
        ``factor^2``. This is how an input bound is met by a sinusoid without changing what
        one period does (amplitude scaling alone would shrink it by ``factor^(k+1)``)."""
        if not factor > 0:
            raise ValueError(f"retiming factor must be positive, got {factor!r}")
        return replace(self, a=self.a * factor, b=self.b * factor, T=self.T / factor)

    def with_sign(self, s: float) -> "Sinusoid":
        """The same motion with the sign of the coefficient equal to ``s`` (flips ``b``)."""
        c = self.coefficient
        if c == 0 or s == 0:
            return self
        return self if (c > 0) == (s > 0) else replace(self, b=-self.b)

    def command(self, t0: float, t: float, phase: str = "",
                diagnostics: dict[str, float] | None = None) -> Command:
        """The command of this period (started at ``t0``) valid at time ``t``; ends at t0+T."""
        return Command(u=self.law(t0), phase=phase, diagnostics=dict(diagnostics or {}),
                       until=t0 + self.T)


class SinusoidLaw:
    """``u(t)`` of one period of a :class:`Sinusoid` started at ``t0``: an array by calling
    it, the same numbers as plain floats by :meth:`values` (for per-tick arithmetic)."""

    __slots__ = ("_t0", "_w", "_kw", "_zeros", "_ia", "_ib", "_a", "_b")

    def __init__(self, motion: Sinusoid, t0: float) -> None:
        w = 2.0 * math.pi / motion.T
        self._t0, self._w, self._kw = t0, w, motion.k * w
        self._zeros = [0.0] * motion.m
        self._ia, self._ib, self._a, self._b = motion.a_input, motion.b_input, motion.a, motion.b

    def values(self, t: float) -> list[float]:
        """``u(t)`` as a list of floats."""
        s = t - self._t0
        out = self._zeros.copy()
        out[self._ia] = self._a * math.sin(self._w * s)
        out[self._ib] = self._b * math.cos(self._kw * s)
        return out

    def __call__(self, t: float) -> np.ndarray:
        return np.array(self.values(t))


@dataclass(frozen=True)
class FourSegment:
    """The four-segment switching sequence (thesis (2.80), Appendix A).

    ``(u_a, u_b) = (1, 0), (0, 1), (-1, 0), (0, -1)`` (times ``amplitude``), each for
    ``delta`` seconds; net ``x(4 delta) - x(0) = amplitude^2 delta^2 [g_a, g_b] + O(delta^3)``.
    ``sign = -1`` swaps the order of the middle segments' roles (``b`` first), reversing the
    bracket. Indices are 0-based.
    """

    m: int
    a_input: int
    b_input: int
    delta: float = 0.1
    sign: float = 1.0
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        _check_input_pair(self.m, self.a_input, self.b_input)
        if not self.delta > 0:
            raise ValueError(f"segment length delta must be positive, got {self.delta!r}")
        if self.sign not in (1.0, -1.0):
            raise ValueError(f"sign must be +1 or -1, got {self.sign!r}")

    @property
    def coefficient(self) -> float:
        """Leading-order displacement along ``[g_a, g_b]`` over the four segments."""
        return self.sign * (self.amplitude * self.delta) ** 2

    @property
    def duration(self) -> float:
        return 4.0 * self.delta

    def segments(self) -> list[np.ndarray]:
        """The four constant input vectors, in order."""
        first, second = (self.a_input, self.b_input) if self.sign > 0 else (
            self.b_input, self.a_input)
        out = []
        for idx, val in ((first, 1.0), (second, 1.0), (first, -1.0), (second, -1.0)):
            u = np.zeros(self.m)
            u[idx] = val * self.amplitude
            out.append(u)
        return out

    def scaled(self, factor: float) -> "FourSegment":
        """Segment length times ``factor``: the coefficient scales by ``factor^2``."""
        return replace(self, delta=self.delta * factor)

    def retimed(self, factor: float) -> "FourSegment":
        """Amplitude times ``factor``, segment length divided by it: the same path (and net
        ``(amplitude delta)^2`` bracket motion) at lower input peaks, cf. :meth:`Sinusoid.retimed`."""
        if not factor > 0:
            raise ValueError(f"retiming factor must be positive, got {factor!r}")
        return replace(self, amplitude=self.amplitude * factor, delta=self.delta / factor)

    def with_sign(self, s: float) -> "FourSegment":
        return replace(self, sign=1.0 if s > 0 else -1.0) if s != 0 else self

    def command(self, t0: float, t: float, phase: str = "",
                diagnostics: dict[str, float] | None = None) -> Command:
        """The segment command valid at ``t`` of the sequence started at ``t0``.

        Segment boundaries are ``t0 + j delta``; a call exactly at a boundary gets the next
        segment (the simulator calls back at ``t == until``).
        """
        ends = [t0 + (j + 1) * self.delta for j in range(4)]
        for j, end in enumerate(ends):
            if t < end:
                return Command(u=self.segments()[j], phase=phase,
                               diagnostics=dict(diagnostics or {}), until=end)
        raise ValueError(f"time {t} is after the end {ends[-1]} of the four-segment sequence")


Motion = Sinusoid | FourSegment


# ----------------------------------------------------------------------------------------
# Protocol for a virtual motion (docs/thesis/guiding_functions.md#realising-a-virtual-motion)
# ----------------------------------------------------------------------------------------


@dataclass
class MotionPeriod:
    """Book-keeping of the period in force: the motion, its start, the value it aimed at."""

    motion: Motion
    t0: float
    error_before: float
    predicted_change: float
    end: float = field(init=False)
    _law: SinusoidLaw | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.end = self.t0 + self.motion.duration

    def command(self, t: float, phase: str = "",
                diagnostics: dict[str, float] | None = None) -> Command:
        """The motion's command at ``t`` (a sinusoid's law built once per period)."""
        if not isinstance(self.motion, Sinusoid):
            return self.motion.command(self.t0, t, phase, diagnostics)
        if self._law is None:
            self._law = self.motion.law(self.t0)
        return Command(u=self._law, phase=phase, diagnostics=dict(diagnostics or {}),
                       until=self.end)


@dataclass
class BracketMotion:
    """Move a scalar quantity ``q(x)`` to a target along a bracket, whole periods at a time.

    Implements the protocol of docs/thesis/guiding_functions.md#realising-a-virtual-motion
    (thesis §3.6): the sign of each period is chosen from the predicted
    first-order change ``coefficient * L_b q`` (``b = ad^k_{g_a} g_b`` evaluated at the start
    of the period on the true fields), the amplitude of a period is scaled down
    (by ``(need/full)^(1/(k+1))`` for sinusoids, ``^(1/2)`` for four segments) so that the
    predicted change lands on the target instead of overshooting it, only whole periods are
    applied, the error is re-evaluated after each, and a period that made the error larger
    halves the amplitude for the rest of the motion (``max_halvings`` bound, then
    :class:`ControllerFailure`).

    Args:
        system: the real system (its true fields give the bracket direction).
        base: the full-size motion (a :class:`Sinusoid` or a :class:`FourSegment`); its depth
            and input indices fix the bracket.
        max_halvings: how many times the amplitude may be halved before giving up.
        progress_margin: a period moved the quantity the wrong way only if ``|error|`` grew
            by more than this. 0 (the ideal model): any growth. A sampled loop reads the error
            through its sensor; growth within the sensor's (or its filter's) noise says
            nothing about the period, and halving on it shrinks the motion until it fails.
    """

    system: DriftFreeSystem
    base: Motion
    max_halvings: int = 8
    progress_margin: float = 0.0
    _bracket_num: Callable[[np.ndarray], np.ndarray] = field(init=False, repr=False)
    _period: MotionPeriod | None = field(default=None, init=False, repr=False)
    _amplitude: float = field(default=1.0, init=False, repr=False)
    _halvings: int = field(default=0, init=False, repr=False)
    last_halvings: int = field(default=0, init=False)
    """Amplitude halvings that the last finished motion needed (diagnostics)."""
    last_periods: int = field(default=0, init=False)
    """Periods that the last finished motion used."""
    _periods: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.base.m != self.system.m:
            raise ValueError(f"motion has m={self.base.m} inputs, system {self.system.name} "
                             f"has {self.system.m}")
        k = self.base.k if isinstance(self.base, Sinusoid) else 1
        vf = ad_field(self.system.fields, self.system.symbols, self.base.a_input,
                      self.base.b_input, k)
        self._bracket_num = lambdify_field(vf, self.system.symbols)

    @property
    def depth(self) -> int:
        return self.base.k if isinstance(self.base, Sinusoid) else 1

    def bracket(self, x: np.ndarray) -> np.ndarray:
        """``ad^k_{g_a} g_b`` of the true fields at ``x``."""
        return self._bracket_num(x)

    def reset(self) -> None:
        """Forget the running period and the amplitude halvings (a new motion)."""
        self._period = None
        self._amplitude = 1.0
        self._halvings = 0
        self._periods = 0

    @property
    def running(self) -> bool:
        return self._period is not None

    def runs_at(self, t: float) -> bool:
        """Whether a period is in force at ``t`` (:meth:`current` gives its command)."""
        p = self._period
        return p is not None and t < p.end

    def current(self, t: float, phase: str = "",
                diagnostics: dict[str, float] | None = None) -> Command | None:
        """The command of the period in force at ``t``, or ``None`` if no period is running
        (none started, or the last one has ended: time to call :meth:`step`)."""
        p = self._period
        if p is not None and t < p.end:
            return p.command(t, phase, diagnostics)
        return None

    def rate(self, quantity: Callable[[np.ndarray], float], x: np.ndarray) -> float:
        """``L_b q(x)`` by a central difference along the bracket field ``b``."""
        v = self.bracket(x)
        nv = float(np.linalg.norm(v))
        if nv == 0.0:
            return 0.0
        h = 1e-6 * max(1.0, float(np.linalg.norm(x))) / nv
        return (quantity(x + h * v) - quantity(x - h * v)) / (2.0 * h)

    def plan(self, x: np.ndarray, error: float, rate: float) -> tuple[Motion, float]:
        """The next period's motion for ``error = q - target`` and ``rate = L_b q``.

        Returns the motion and its predicted change of ``q``.
        """
        full = self.base.scaled(self._amplitude)
        need = -error / rate  # coefficient that would zero the error at first order
        power = self.depth + 1 if isinstance(full, Sinusoid) else 2
        motion = full.with_sign(need)
        c_full = abs(motion.coefficient)
        if abs(need) < c_full:
            motion = motion.scaled((abs(need) / c_full) ** (1.0 / power))
        return motion, motion.coefficient * rate

    def step(self, t: float, x: np.ndarray, quantity: Callable[[np.ndarray], float],
             target: float = 0.0, tol: float = 1e-10, phase: str = "",
             diagnostics: dict[str, float] | None = None) -> Command | None:
        """One call of the protocol at time ``t`` with measured state ``x``.

        While a period is running the command of that period is returned. At a period end
        (or at the first call) the error ``q(x) - target`` is evaluated: ``None`` is returned
        when ``|error| <= tol`` (the motion is finished and the protocol is reset), otherwise a
        new whole period is started.
        """
        running = self.current(t, phase, diagnostics)
        if running is not None:
            return running
        error = float(quantity(x)) - target
        if self._period is not None:
            before = self._period.error_before
            self._period = None
            if abs(error) > abs(before) + self.progress_margin:
                self._halvings += 1
                if self._halvings > self.max_halvings:
                    raise ControllerFailure(
                        f"bracket motion: {self._halvings} periods moved the guarded quantity "
                        f"the wrong way (error {before:.3g} -> {error:.3g}); amplitude halved "
                        f"{self.max_halvings} times without progress")
                self._amplitude *= 0.5
        if abs(error) <= tol:
            self.last_halvings, self.last_periods = self._halvings, self._periods
            self.reset()
            return None
        r = self.rate(quantity, x)
        if r == 0.0 or not math.isfinite(r):
            raise ControllerFailure(
                f"bracket motion: the bracket field does not move the guarded quantity at "
                f"x = {np.round(x, 6).tolist()} (rate {r})")
        motion, predicted = self.plan(x, error, r)
        self._period = MotionPeriod(motion, float(t), error, predicted)
        self._periods += 1
        return self._period.command(float(t), phase, diagnostics)
