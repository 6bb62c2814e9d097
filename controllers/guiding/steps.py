"""The step machinery of the Chapter 2 strategies (thesis §2.2-§2.6).

Every Chapter 2 strategy (the rectified form of ``controllers.guiding.rectified_form`` and the
car strategies of ``controllers.guiding.car``) is written in it: a :class:`GuardedStep` is one
"apply u until c(x) = 0" of the thesis, with latching, the coordinates it must leave untouched
(how a disturbance is recognised), and :class:`StepStrategy` turns a *program* -- a Python
generator that yields steps in the order the thesis lists them and receives the state at which
each one ended -- into a feedback that decides from the measured state at every call.

What a real vehicle needs around the thesis algorithm (input bounds, the speed scaling of
Remark 2.3, tolerances, the disturbance test, the bound on cycles, the approach factor) is
:class:`~controllers.guiding.practicalities.Practicalities`, re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Generator, Iterator, Sequence

import numpy as np

# The practicalities are re-exported: the strategies are declared with them from here.
from controllers.guiding.practicalities import (  # noqa: F401
    PRACTICALITY_DEFAULTS, SPEED_SCALINGS, Practicalities, split_practicalities)
from controllers.guiding.primitives import InputBounds, sign
from envs.control import Command, ControllerFailure
from envs.drift_free import DriftFreeSystem

Guard = Callable[[np.ndarray], float]
_FLOAT = np.dtype(float)

DONE_HYSTERESIS = 2.0
"""Once ``V <= eps`` (phase "done"), the strategy restarts only when V exceeds this many eps."""


# ----------------------------------------------------------------------------------------
# Steps: "apply u until c(x) = 0", with latching
# ----------------------------------------------------------------------------------------


@dataclass
class GuardedStep:
    """One step of a Chapter 2 strategy: a constant input held until a guard reaches zero.

    Attributes:
        phase: the thesis' name of the step (``"1"``, ``"2b"``, ``"1c"``, ``"2b.ii"``…).
        u: the input vector while no control is latched.
        exits: guards ``c``; the step ends at the first zero of any of them (each is read
            with the sign it had at the start, so an overshoot by a sampled loop also ends it).
        latches: ``(input index, guard)``: the input is set to zero for good the first time
            its guard changes sign (latching, Chapter 2); when all latched inputs are off the
            step ends.
        frozen: coordinates this step's input does not move; their drift beyond the
            disturbance tolerance means the state was pushed off the manoeuvre.
        info: extra diagnostics (repetition counters, targets).
        feedback: optional ``x -> u`` evaluated at every call instead of the constant ``u``
            (a step whose input is a feedback of the measured state, e.g. the arc (2.94)
            re-evaluated along the way); latched inputs are still set to zero.
        restart_on_drift: whether drift of a frozen coordinate restarts the program at
            Step 1 (the thesis' disturbance re-entry). ``False`` for steps whose target does
            not depend on the drifted coordinates and whose successor reads the state anew:
            the drift is counted (``drifts``) and the step runs to its guard.
    """

    phase: str
    u: np.ndarray
    exits: Sequence[Guard] = ()
    latches: Sequence[tuple[int, Guard]] = ()
    frozen: Sequence[int] = ()
    info: dict[str, float] = field(default_factory=dict)
    feedback: Callable[[np.ndarray], np.ndarray | Sequence[float]] | None = None
    restart_on_drift: bool = True
    x_start: np.ndarray | None = None
    exit_signs: list[float] = field(default_factory=list)
    latch_signs: list[float] = field(default_factory=list)
    latched: set[int] = field(default_factory=set)
    _scaled_input: tuple | None = field(default=None, repr=False)
    _active: tuple | None = field(default=None, repr=False)
    _tick: Callable | None = field(default=None, repr=False)

    def start(self, x: np.ndarray) -> None:
        """Record the entry state and the entry signs of every guard."""
        self.x_start = np.array(x, dtype=float, copy=True)
        self.exit_signs = [sign(c(x)) for c in self.exits]
        self.latch_signs = [sign(c(x)) for _, c in self.latches]
        self.latched = set()
        self._scaled_input = None
        self._active = None
        self._tick = None

    def input(self, x: np.ndarray | None = None) -> np.ndarray:
        """The step's input at state ``x`` (``feedback(x)`` if set, else ``u``), latches off."""
        source = self.u if self.feedback is None or x is None else self.feedback(x)
        u = np.array(source, dtype=float, copy=True)
        for k in self.latched:
            u[self.latches[k][0]] = 0.0
        return u

    def input_values(self, x: Sequence[float]) -> list[float]:
        """:meth:`input` as plain floats (``x``: the state as a sequence of floats)."""
        source = self.u if self.feedback is None else self.feedback(x)
        u = source.tolist() if isinstance(source, np.ndarray) else list(map(float, source))
        for k in self.latched:
            u[self.latches[k][0]] = 0.0
        return u

    def active_guards(self) -> list[Guard]:
        """The exits and the guards of the inputs not latched off."""
        return list(self.active_guard_tuple())

    def active_guard_tuple(self) -> tuple[Guard, ...]:
        """:meth:`active_guards` as a tuple, built once between latches."""
        cached = self._active
        if cached is None or cached[0] != len(self.latched):
            guards = list(self.exits)
            guards += [c for k, (_, c) in enumerate(self.latches) if k not in self.latched]
            cached = self._active = (len(self.latched), tuple(guards))
        return cached[1]


@dataclass(frozen=True)
class _HeldInput:
    """What the commands of a step of constant input share until its next latch, prepared
    once: its scaled input (:meth:`StepStrategy._scaled`) as floats and as a read-only array,
    the factor applied, the active guards and the Euler step along the input (for the
    approach factor)."""

    latched: int
    u: list[float]
    factor: float
    array: np.ndarray
    guards: tuple[Guard, ...]
    ahead: Callable[[Sequence[float], float], list[float]]


@dataclass(frozen=True)
class CycleRecord:
    """Entry into Step 2 of one cycle: the point ``p`` of the impasse set and ``V(p)``."""

    cycle: int
    t: float
    p: tuple[float, ...]
    V: float


Program = Generator[GuardedStep, np.ndarray, None]

_RESTART = object()
"""What the call of a running step returns when a frozen coordinate drifted (Step 1 again)."""


class StepStrategy:
    """A feedback built from a program of :class:`GuardedStep` (base of the Chapter 2 strategies).

    Subclasses implement ``_program(x0)``: a generator that yields the steps in the thesis'
    order and receives (``x = yield step``) the state at which each step ended, so the
    algorithm reads like the thesis; steps whose guard is already zero are simply not yielded.
    At every call the measured state decides: ``V <= eps`` gives phase ``"done"``; a step
    whose frozen coordinates drifted restarts the program (Step 1); a finished step hands the
    state to the program for the next one. ``guiding_values(x)`` gives the diagnostics.
    """

    def __init__(self, system: DriftFreeSystem, practical: Practicalities) -> None:
        self.system = system
        self.practical = practical
        self.bounds = InputBounds.of(practical.input_bounds, system.m)
        self._scale_by_V = practical.speed_scaling == "V"
        # the tolerances read at every call
        self._switch_tol, self._eps = practical.switch_tol, practical.eps
        self._disturbance_tol = practical.disturbance_tol
        self._approach = practical.approach_time is not None
        self._done_input: tuple[np.ndarray, float] | None = None
        self._program_gen: Program | None = None
        self._step: GuardedStep | None = None
        self.cycle = 0
        self.step1_passes = 0
        self.restarts = 0
        self.drifts = 0
        self.history: list[CycleRecord] = []
        self._t = 0.0
        self._done = False

    # -- to be provided by a strategy ----------------------------------------------------
    def _program(self, x0: np.ndarray) -> Iterator[GuardedStep]:  # pragma: no cover
        raise NotImplementedError

    def guiding_values(self, x: np.ndarray) -> dict[str, float]:  # pragma: no cover
        raise NotImplementedError

    # -- bookkeeping shared by the programs ---------------------------------------------
    def V(self, x: np.ndarray) -> float:
        return self.guiding_values(x)["V"]

    def _begin_cycle(self, p: np.ndarray) -> None:
        """Record the entry ``p`` into Step 2 and count a cycle.

        The entry is recorded even when the bound is exhausted (the record tells how far the
        strategy got); then :class:`envs.control.ControllerFailure` is raised.
        """
        self.history.append(
            CycleRecord(self.cycle + 1, self._t, tuple(float(v) for v in p), self.V(p))
        )
        if self.cycle >= self.practical.max_cycles:
            raise ControllerFailure(
                f"{type(self).__name__}: bound of {self.practical.max_cycles} cycles exhausted "
                f"with V = {self.V(p):.3e} at the impasse set (raise max_cycles; see the "
                f"strategy's docs for the parameters that shorten convergence)"
            )
        self.cycle += 1
        self.step1_passes = 0

    def _count_step1_pass(self, x: np.ndarray) -> None:
        self.step1_passes += 1
        if self.step1_passes > self.practical.max_step1_passes:
            raise ControllerFailure(
                f"{type(self).__name__}: Step 1 did not reach the impasse set within "
                f"{self.practical.max_step1_passes} passes (last state {np.round(x, 6).tolist()})"
            )

    # -- Controller protocol ---------------------------------------------------------------
    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        self.system.check_state(x0, "initial state")
        self._program_gen = None
        self._step = None
        self.cycle = 0
        self.step1_passes = 0
        self.restarts = 0
        self.drifts = 0
        self.history = []
        self._t = float(t0)
        self._done = False

    def __call__(self, t: float, x: np.ndarray) -> Command:
        # The per-call tests read the state as plain floats (the same values as x's entries).
        if type(x) is not np.ndarray or x.dtype is not _FLOAT:
            x = np.asarray(x, dtype=float)
        return self._decide(t, x.tolist())

    def _decide(self, t: float, xs: list[float]) -> Command:
        """:meth:`__call__` at the state ``xs`` given as a list of floats (the program and the
        steps' records get arrays of the same values)."""
        self._t = float(t)
        eps = self._eps
        # The guiding functions depend on x alone, which this call does not change.
        values = self.guiding_values(xs)
        V = values["V"]
        for _ in range(10_000):
            if V <= eps or (self._done and V <= DONE_HYSTERESIS * eps):
                # Remark 2.4: practical termination. A disturbance that pushes V above
                # DONE_HYSTERESIS * eps restarts at Step 1 (the margin avoids chattering on
                # measurement noise at the threshold).
                self._done = True
                self._program_gen, self._step = None, None
                return self._done_command(values)
            self._done = False
            step = self._step
            if step is None:
                self._step = self._next_step(np.array(xs))
                continue
            tick = step._tick
            if tick is None:
                tick = step._tick = self._running(step)
            command = tick(t, xs, V, values)
            if command is _RESTART:
                self.restarts += 1
                self._program_gen, self._step = None, None
                continue
            if command is None:  # the step has ended
                self._step = self._next_step(np.array(xs))
                continue
            return command
        raise ControllerFailure(f"{type(self).__name__}: no step with a nonzero guard (stalled)")

    def _next_step(self, x: np.ndarray) -> GuardedStep:
        try:
            if self._program_gen is None:
                self._program_gen = self._program(np.array(x, copy=True))
                step = next(self._program_gen)
            else:
                step = self._program_gen.send(np.array(x, copy=True))
        except StopIteration:
            self._program_gen = None
            raise ControllerFailure(f"{type(self).__name__}: the step program ended") from None
        except BaseException:
            self._program_gen = None
            raise
        step.start(x)
        return step

    def _approach_factor(self, x: list[float], u: list[float], guards: Sequence[Guard],
                         values: list[float] | None = None,
                         along: Callable[[Sequence[float], float], list[float]] | None = None
                         ) -> float:
        """``max(approach_floor, tau / approach_time)`` (at most 1), ``tau`` the time until
        the nearest guard reaches zero along ``x' = G(x) u`` (its rate by a forward
        difference); 1 if no guard is approached. ``values``: the guards at ``x`` if known;
        ``along``: ``(x, h) -> euler_step(x, u, h)`` if prepared."""
        if not guards or not any(u):
            return 1.0
        dt = 1e-4
        ahead = self.system.euler_step(x, u, dt) if along is None else along(x, dt)
        if values is None:
            values = [c(x) for c in guards]
        if len(guards) == 1:
            now = values[0]
            rate = (guards[0](ahead) - now) / dt
            if not now * rate < 0.0:
                return 1.0
            tau = -now / rate
        else:
            tau = math.inf
            for c, now in zip(guards, values):
                rate = (c(ahead) - now) / dt
                if now * rate < 0.0:
                    time_to_zero = -now / rate
                    if time_to_zero < tau:  # min(tau, time_to_zero)
                        tau = time_to_zero
        # tau > 0 (the product of a guard and its rate is < 0), and not NaN (a NaN time to zero
        # is never < tau): finite unless no guard is approached or one only at infinite speed
        if tau == math.inf:
            return 1.0
        p = self.practical
        # min(1, max(approach_floor, tau / approach_time))
        s = tau / p.approach_time
        if not s > p.approach_floor:
            s = p.approach_floor
        return s if s < 1.0 else 1.0

    def _scaled(self, u: Sequence[float], V: float | None) -> tuple[list[float], float]:
        """``u`` times V (with ``speed_scaling="V"`` and ``V`` given), then scaled into the
        input bounds; and the factor applied."""
        factor = V if V is not None and self._scale_by_V else 1.0
        # Plain floats for the 2-6 inputs: the same IEEE products as numpy's, elementwise
        # (a product by 1.0 is the number itself, so it is left out).
        u = [v * factor for v in u] if factor != 1.0 else list(u)
        if self.bounds is not None:
            s = self.bounds.factor(u)
            if s != 1.0:
                u = [v * s for v in u]
                factor *= s
        return u, factor

    def _step_input(self, step: GuardedStep, xs: list[float], V: float) -> tuple[list[float], float]:
        """The step's input at ``xs`` scaled by :meth:`_scaled`; a step of constant input
        keeps it until its next latch (the same numbers, computed once per phase)."""
        u, factor, _ = self._step_input_array(step, xs, V)
        return u, factor

    def _step_input_array(self, step: GuardedStep, xs: list[float],
                          V: float) -> tuple[list[float], float, np.ndarray | None]:
        """:meth:`_step_input` and, for a step of constant input, that input as a read-only
        array (made once per latch; commands of the step share it)."""
        if step.feedback is not None or self._scale_by_V:
            return (*self._scaled(step.input_values(xs), V), None)
        key = len(step.latched)
        cached = step._scaled_input
        if cached is None or cached[0] != key:
            u, factor = self._scaled(step.input_values(xs), V)
            array = np.array(u)
            array.flags.writeable = False
            cached = step._scaled_input = (key, u, factor, array)
        return cached[1], cached[2], cached[3]

    def _running(self, step: GuardedStep) -> Callable[[float, list[float], float, dict],
                                                      Command | object | None]:
        """The call of the running ``step``, prepared when it starts: ``(t, xs, V, values) ->``
        its command at the state ``xs`` (``V``, ``values``: ``guiding_values(xs)`` of this
        call, which become the diagnostics), ``None`` once it has ended, or ``_RESTART``.

        In order: the disturbance test (a frozen coordinate more than ``disturbance_tol``
        from its value at the step's start: ``_RESTART``, the re-entry at Step 1, or, for a
        step that does not restart on drift, a drift counted and the reference moved to the
        state); the latches (an input is off for good once its guard, signed by its value at
        the start, is ``<= switch_tol``); the exits (the same test; the step ends there, or
        when every latched input is off); then the command: the step's input scaled by
        :meth:`_scaled` (a constant input made once per latch, :class:`_HeldInput`), times
        the approach factor, until its active guards reach zero.
        """
        exits, exit_signs = tuple(step.exits), tuple(step.exit_signs)
        single = exits[0] if len(exits) == 1 else None
        single_sign = exit_signs[0] if single is not None else 0.0
        latches, latch_signs, latched = tuple(step.latches), tuple(step.latch_signs), step.latched
        frozen, restart = tuple(step.frozen), step.restart_on_drift
        tol, dtol = self._switch_tol, self._disturbance_tol
        constant = step.feedback is None and not self._scale_by_V
        period = self.practical.scale_period if self._scale_by_V else None
        approach, approach_factor = self._approach, self._approach_factor
        phase, info = step.phase, step.info
        reference = [step.x_start, step.x_start.tolist()]  # the frozen values, as floats
        held: list[_HeldInput | None] = [None]

        def tick(t: float, xs: list[float], V: float, values: dict) -> Command | object | None:
            if frozen:
                if reference[0] is not step.x_start:
                    reference[:] = step.x_start, step.x_start.tolist()
                x_start, drifted = reference[1], False
                for i in frozen:  # max |drift| > dtol; a NaN drift is no drift (numpy's max)
                    d = abs(xs[i] - x_start[i])
                    if d != d:
                        drifted = False
                        break
                    if d > dtol:
                        drifted = True
                if drifted:
                    if restart:
                        return _RESTART
                    # Counted per disturbance_tol of drift: the reference moves to the state.
                    self.drifts += 1
                    step.x_start = np.array(xs)
            latch_values = None
            if latches:
                latch_values = []  # of the inputs still on, in the order of active_guards
                for k, ((_, c), s) in enumerate(zip(latches, latch_signs)):
                    if k not in latched:
                        value = c(xs)
                        if s * value <= tol:
                            latched.add(k)
                        else:
                            latch_values.append(value)
            if single is not None:
                value = single(xs)
                if single_sign * value <= tol:
                    return None
                guard_values = [value]
            else:
                guard_values = [c(xs) for c in exits]
                for v, s in zip(guard_values, exit_signs):
                    if s * v <= tol:
                        return None
            if latches and len(latched) == len(latches):
                return None
            if latch_values:
                guard_values += latch_values
            if constant:
                h = held[0]
                if h is None or h.latched != len(latched):
                    u, factor, array = self._step_input_array(step, xs, V)
                    h = held[0] = _HeldInput(len(latched), u, factor, array,
                                             step.active_guard_tuple(),
                                             self.system.held_euler_step(u))
                u, factor, array, guards, along = h.u, h.factor, h.array, h.guards, h.ahead
            else:
                u, factor = self._scaled(step.input_values(xs), V)
                array, along, guards = None, None, step.active_guard_tuple()
            if phase == "done":  # (no step is named so; _emit treats that phase apart)
                return self._emit(t, xs, phase, u, factor, guards, info, values=values,
                                  guard_values=guard_values, u_array=array)
            # _emit of a phase other than "done", with its numbers in the same order
            values["cycle"] = float(self.cycle)
            until = None if period is None else t + period
            if approach:
                s = approach_factor(xs, u, guards, guard_values, along)
                if s != 1.0:
                    u, factor, array = [v * s for v in u], factor * s, None
            values["speed_factor"] = factor
            if info:
                values.update(info)
            return Command(array if array is not None else np.array(u), phase, values, guards,
                           until)

        return tick

    def _done_command(self, values: dict[str, float]) -> Command:
        """:meth:`_emit` of phase ``"done"``: the zero input (scaled by :meth:`_scaled`, made
        once as a read-only array), no guards, ``values`` of this call as the diagnostics."""
        done = self._done_input
        if done is None:
            u, factor = self._scaled([0.0] * self.system.m, None)
            array = np.array(u)
            array.flags.writeable = False
            done = self._done_input = (array, factor)
        values["cycle"] = float(self.cycle)
        values["speed_factor"] = done[1]
        return Command(done[0], "done", values, ())

    def _emit(self, t: float, x: Sequence[float], phase: str, u: list[float], factor: float,
              guards: Sequence[Guard], info: dict[str, float] | None = None,
              values: dict[str, float] | None = None,
              guard_values: list[float] | None = None,
              u_array: np.ndarray | None = None) -> Command:
        """The command of ``phase`` with the input ``u`` already scaled by ``factor``
        (:meth:`_scaled`), then by the approach factor if the practicalities ask;
        ``values``: ``guiding_values(x)`` if known (a dict of this call, which becomes the
        command's diagnostics), ``guard_values``: the ``guards`` at ``x`` if known,
        ``u_array``: ``u`` as a read-only array if there is one."""
        diagnostics = dict(self.guiding_values(x)) if values is None else values
        diagnostics["cycle"] = float(self.cycle)
        p = self.practical
        until = None
        if phase != "done":
            if p.speed_scaling == "V":
                until = t + p.scale_period
            if p.approach_time is not None:
                s = self._approach_factor(x, u, guards, guard_values)
                if s != 1.0:
                    u, factor, u_array = [v * s for v in u], factor * s, None
        diagnostics["speed_factor"] = factor
        if info:
            diagnostics.update(info)
        # positional: u, phase, diagnostics, guards, until (the order of Command's fields)
        return Command(u_array if u_array is not None else np.array(u), phase, diagnostics,
                       guards if type(guards) is tuple else tuple(guards), until)
