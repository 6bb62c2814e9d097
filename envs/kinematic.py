"""The ideal kinematic model: closed-loop integration of ``x' = G(x) u`` with exact switching.

This is the world in which the thesis' claims (dead-beat parking, exponential rates) must hold
exactly: the drift-free model ``x' = sum_i g_i(x) u_i`` (docs/thesis/README.md) is integrated with
an 8th-order Runge-Kutta method (Dormand-Prince DOP853) at tight tolerances, and every switching
surface of a strategy (a :class:`~envs.control.Command` guard) is located by root finding on the
integrator's dense output, so that the controller is asked again with the state *on* the
surface, as in the thesis' switching rules (Chapters 2-3) and sampled/sinusoidal pieces
(Chapter 4). A command's input may be a state feedback ``k(t, x)``: the closed loop
``x' = G(x) k(t, x)`` of a continuous law (the smooth baselines, Remark 4.4's continuous
interception) is then integrated as it is, not held between controller calls.

Why the ``DOP853`` stepper and not ``solve_ivp`` around it: ``solve_ivp`` counts a step whose
two ends both have an event value of exactly zero as a crossing (its test is ``g <= 0 <=
g_new``), so a guard that stays on its surface (e.g. ``y`` while driving along ``y = 0``) would
end its command at once, and it builds a dense interpolant on every step. The loop below
drives the same stepper (``scipy.integrate.DOP853``, what ``solve_ivp(method="DOP853")``
uses), evaluates the guards at every accepted step, and builds the dense output only for the
steps in which something has to be located or sampled; ``envs.kinematic_events`` locates it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import sympy as sp
from scipy.integrate import DOP853

from envs import knobs
from envs import systems as _systems
from envs.control import Command, Controller, ControllerFailure
from envs.drift_free import DriftFreeSystem
from envs.kinematic_events import Event, GuardState, locate
from envs.trajectory import (
    attach_source,
    CHATTERING,
    CONTROLLER_FAILURE,
    CONVERGED,
    DEFAULT_TOL,
    DIVERGED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NAN,
    SIMULATOR_INSTABILITY,
    STALLED,
    TIMEOUT,
    StopRun,
    Trajectory,
    TrajectoryBuilder,
)

__all__ = ["KinematicEnv"]

# Accepted steps shorter than this (relative to max(1, |t|)) are at the resolution of the time
# axis; this many in a row end the command (see KinematicEnv, "simulator_instability").
_TINY_STEP = 1e-12
_MAX_TINY_STEPS = 10
# A state this close to the domain boundary where the integrator cannot go on has reached it.
_NEAR_BOUNDARY = 1e-6
CHATTER_WINDOW = 1.0
"""Length [s of simulated time] of the sliding window of the chattering rule (KinematicEnv)."""
CHATTER_SWITCHES = 1000
"""Most switches allowed within any CHATTER_WINDOW (KinematicEnv): with unit controls a
thesis strategy's motions last about as long as the distances they remove, so a thousand of
them in one second is a Zeno-like accumulation (switching surfaces re-crossed on ever shorter
motions), not a manoeuvre; a command every 10 ms of a sampled loop is a tenth of it even if
each one changed its phase (docs/architecture.md gives the measured margins)."""


class _NonFinite(Exception):
    """Raised from inside the right-hand side when the input or the velocity is not finite."""

    def __init__(self, t: float, what: str) -> None:
        super().__init__(what)
        self.t = t
        self.what = what



@dataclass
class _Stop:
    status: str
    reason: str


@dataclass
class _RunState:
    """What a rollout has reached; kept outside the loop so an interrupt can still report it."""

    t0: float
    t: float
    x: np.ndarray
    builder: TrajectoryBuilder
    last_command: Command | None = None
    last_sample_t: float = -math.inf
    n_steps: int = 0
    n_fev: int = 0
    stalled_phases: list[str] = field(default_factory=list)
    recent_switches: deque = field(default_factory=deque)  # (t, phase) in the chatter window
    max_window_switches: int = 0


class KinematicEnv:
    """The ideal-model world: a controller drives ``x' = G(x) u`` of a catalogued system.

    Math: between two controller calls the input is the command's ``u`` (a constant vector,
    or a function ``u(t)`` of the absolute time) or its state feedback ``k(t, x)``, and the
    state follows ``x' = G(x) u = sum_i g_i(x) u_i`` (docs/thesis/README.md), resp.
    ``x' = G(x) k(t, x)``, integrated with DOP853 at ``rtol`` / ``atol``. A feedback should be
    smooth along each command: a law with switching surfaces gives one command per piece, with
    the surfaces as guards, so that the integrator never steps across a discontinuity. A
    command ends at the first of

    * a guard crossing zero (a switching surface of the strategy), located in time by Brent's
      method on the dense output (about 1e-15 relative); the crossing time is appended to
      ``switch_times``;
    * ``t == command.until`` — the very float of the command, so that controllers can compare
      times exactly;
    * ``t_final``.

    The controller is then asked again at that time with the state reached there.

    Guard rule (a command is usually issued with the state *on* a surface): a guard whose value
    at the start of its command is within ``guard_tol`` of zero is "on its surface" and cannot
    end the command there. It takes the side of the first point of the motion at which
    ``|guard| > guard_tol`` (probed at interior points of each step, so that a leave-and-return
    within one step is seen), and from then on a genuine return through zero from that side
    ends the command. A guard that stays within ``guard_tol`` of zero never ends its command.
    A guard that starts farther than ``guard_tol`` from zero ends the command at its first sign
    change. A double crossing inside one accepted step of a guard already off its surface is
    not seen (as with any step-wise event detection; bound the step with ``max_step``).

    Stopping rules (status from ``envs.trajectory``):

    * ``converged``: ``||x - set_point|| <= tol``, checked at every command boundary (also
      before the first call) and, inside a feedback command (which usually lasts until its
      law has converged), located like a guard: the run ends at the first time ``||x -
      set_point|| <= tol`` (rounded to the inside of the ball);
    * ``timeout``: ``t_final`` reached;
    * ``left_domain``: the domain margin ``min_k h_k(x)`` crosses zero, located like a guard;
      the reason names the violated constraint. Where ``G`` is singular on the boundary
      (``tan(phi)`` of the car at ``|phi| = pi/2`` while driving) the integrator cannot reach
      it: ten accepted steps in a row shorter than 1e-12 (relative to ``max(1, |t|)``), or a
      failed step, within a margin of 1e-6 also count as leaving (the state kept is the last
      accepted one, about 1e-9 inside);
    * ``diverged``: ``||x||`` crosses ``divergence_bound``, located like a guard;
    * ``nan``: a non-finite input or velocity (the state kept is the last finite one);
    * ``controller_failure``: the controller raised ``ControllerFailure`` (its message is the
      reason; also from a feedback ``k(t, x)`` during integration, keeping the last accepted
      state), or it issued ``max_commands`` commands without the run ending otherwise (a
      strategy of the thesis parks in a bounded number of motions; one that needs more is
      failing, not the simulator);
    * ``stalled``: more than ``max_stalled`` consecutive commands each advancing time by less
      than ``stall_time`` (the reason names their phases);
    * ``chattering``: more than ``chatter_switches`` switches within a window of
      ``chatter_window`` seconds of simulated time (the reason names the phases). A *switch*
      is a command boundary at which the motion changes: the command before ended on a guard
      (a switching surface), or the new command has another phase label. Commands that end
      on their ``until`` with the same phase (a sampled or held loop, the re-evaluation of
      Remark 2.3's speed scaling, whole periods of a sinusoid) are not switches, however
      often they come. The largest count seen in any window is ``meta["max_window_switches"]``.
    * ``simulator_instability``: the same collapse of the step size farther from the domain
      boundary (a singularity of ``G`` inside the domain);
    * ``interrupted``: ``KeyboardInterrupt``; the samples so far are returned.

    Recording: at every command start the sample ``(t, x, u(t), phase, diagnostics)``; the
    integrator's accepted steps inside the command (``record_steps``); with ``sample_dt``,
    samples on the grid ``t0 + k sample_dt`` from the dense output; and the final point, which
    repeats the input, phase and diagnostics of the last command. The input recorded at a
    sample is the command's input at that sample's ``(t, x)`` (``k(t, x)`` for a feedback) and
    the diagnostics are ``command.diagnostics_at(t, x)``.

    A constant ``u == 0`` moves nothing (no drift), so such a command jumps straight to its
    end without integration.

    Args:
        system: a catalogued system or its name.
        rtol, atol: DOP853 tolerances.
        max_commands: controller calls allowed in one rollout.
        divergence_bound: bound on ``||x||``.
        sample_dt: spacing of extra uniform samples (``None``: none).
        guard_tol: a guard within this of zero at the start of its command is on its surface.
        stall_time, max_stalled: the stall rule above.
        chatter_window, chatter_switches: the chattering rule above (defaults
            ``CHATTER_WINDOW``, ``CHATTER_SWITCHES``).
        max_step: bound on the integrator's step.
        record_steps: record the accepted steps inside each command.
    """

    backend = "kinematic"

    def __init__(
        self,
        system: DriftFreeSystem | str,
        rtol: float = 1e-12,
        atol: float = 1e-12,
        max_commands: int = 100_000,
        divergence_bound: float = 1e6,
        sample_dt: float | None = None,
        guard_tol: float = 1e-10,
        stall_time: float = 1e-13,
        max_stalled: int = 100,
        max_step: float = math.inf,
        record_steps: bool = True,
        chatter_window: float = CHATTER_WINDOW,
        chatter_switches: int = CHATTER_SWITCHES,
    ) -> None:
        self.system = system if isinstance(system, DriftFreeSystem) else _systems.get(system)
        _positive("rtol", rtol)
        _positive("atol", atol)
        _positive("divergence_bound", divergence_bound)
        _positive("guard_tol", guard_tol, allow_zero=True)
        _positive("stall_time", stall_time, allow_zero=True)
        _positive("max_step", max_step)
        if sample_dt is not None:
            _positive("sample_dt", sample_dt)
            if not math.isfinite(sample_dt):
                raise ValueError(f"sample_dt must be finite or None, got {sample_dt!r}")
        knobs.number("max_commands", max_commands, knobs.POSITIVE_INT)
        knobs.number("max_stalled", max_stalled, knobs.NON_NEGATIVE_INT)
        _positive("chatter_window", chatter_window)
        if not math.isfinite(chatter_window):
            raise ValueError(f"chatter_window must be finite, got {chatter_window!r}")
        knobs.number("chatter_switches", chatter_switches, knobs.POSITIVE_INT)
        if not isinstance(record_steps, bool):
            raise knobs.KnobError(f"record_steps = {record_steps!r}: must be true or false")
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.max_commands = int(max_commands)
        self.divergence_bound = float(divergence_bound)
        self.sample_dt = None if sample_dt is None else float(sample_dt)
        self.guard_tol = float(guard_tol)
        self.stall_time = float(stall_time)
        self.max_stalled = int(max_stalled)
        self.max_step = float(max_step)
        self.record_steps = bool(record_steps)
        self.chatter_window = float(chatter_window)
        self.chatter_switches = int(chatter_switches)

    def __repr__(self) -> str:
        return f"KinematicEnv({self.system.name!r}, rtol={self.rtol:g}, atol={self.atol:g})"

    # -- the closed loop -------------------------------------------------------------------
    def rollout(
        self,
        controller: Controller,
        x0: np.ndarray | Sequence[float],
        t_final: float,
        tol: float = DEFAULT_TOL["kinematic"],
        t0: float = 0.0,
        monitor: Callable[[float, np.ndarray, np.ndarray, str], None] | None = None,
    ) -> Trajectory:
        """Run ``controller`` on the ideal model from ``x0`` at ``t0`` until a stopping rule.

        Raises ``DomainError`` (from ``system.check_state``) for an ``x0`` that is not a finite
        state inside the domain, and ``ValueError`` for a bad horizon or tolerance, or for a
        command whose input has the wrong number of components. ``monitor(t, x, u, phase)``
        is called on every sample; a :class:`~envs.trajectory.StopRun` it raises ends the run
        with its status, the samples so far kept.
        """
        sys = self.system
        x = sys.check_state(x0, what="initial state")
        t0 = float(t0)
        t_final = float(t_final)
        if not (math.isfinite(t0) and math.isfinite(t_final)) or t_final < t0:
            raise ValueError(f"need finite t0 <= t_final, got t0={t0!r}, t_final={t_final!r}")
        if not tol >= 0.0:
            raise ValueError(f"tol must be >= 0, got {tol!r}")
        run = _RunState(t0=t0, t=t0, x=x.copy(), builder=TrajectoryBuilder(sys.name, self.backend,
                                                                   sys.n, sys.m))
        run.builder.monitor = monitor
        attach_source(monitor, run.builder.samples_after)
        run.builder.meta.update(rtol=self.rtol, atol=self.atol, guard_tol=self.guard_tol,
                                tol=float(tol), t0=t0, t_final_requested=t_final)
        try:
            controller.reset(x.copy(), t0)
            stop = self._loop(controller, run, t_final, float(tol))
        except KeyboardInterrupt:
            stop = _Stop(INTERRUPTED, f"interrupted at t = {run.t:.6g}; samples so far are kept")
        except StopRun as exc:
            stop = _Stop(exc.status, exc.reason)
        self._append_final(run)
        run.builder.meta.update(n_steps=run.n_steps, n_fev=run.n_fev,
                                max_window_switches=run.max_window_switches)
        return run.builder.finish(stop.status, stop.reason)

    def _loop(self, controller: Controller, run: _RunState, t_final: float, tol: float) -> _Stop:
        sys = self.system
        stalled = 0
        ended_on_guard = False
        while True:
            err = float(np.linalg.norm(run.x - sys.set_point))
            if err <= tol:
                return _Stop(CONVERGED, f"||x - x_set|| = {err:.3g} <= tol = {tol:g} "
                                        f"at t = {run.t:.6g}")
            if run.t >= t_final:
                return _Stop(TIMEOUT, f"t_final = {t_final:g} reached with ||x - x_set|| = "
                                      f"{err:.3g} > tol = {tol:g}")
            if run.builder.n_commands >= self.max_commands:
                return _Stop(CONTROLLER_FAILURE,
                             f"{self.max_commands} commands (max_commands) issued by t = "
                             f"{run.t:.6g} without parking; ||x - x_set|| = {err:.3g}")
            try:
                cmd = controller(run.t, run.x.copy())
            except ControllerFailure as exc:
                return _Stop(CONTROLLER_FAILURE, str(exc) or type(exc).__name__)
            run.builder.n_commands += 1
            previous = run.last_command
            if previous is not None and (ended_on_guard or cmd.phase != previous.phase):
                stop = self._count_switch(run, cmd.phase)
                if stop is not None:
                    return stop
            run.last_command = cmd
            t_start = run.t
            n_guard_switches = len(run.builder.switch_times)
            try:
                stop = self._hold(cmd, run, t_final, tol)
            except ControllerFailure as exc:  # raised by a feedback k(t, x) along the command
                return _Stop(CONTROLLER_FAILURE, str(exc) or type(exc).__name__)
            if stop is not None:
                return stop
            ended_on_guard = len(run.builder.switch_times) > n_guard_switches
            if run.t - t_start < self.stall_time:
                stalled += 1
                run.stalled_phases.append(cmd.phase)
                if stalled > self.max_stalled:
                    phases = ", ".join(sorted({repr(p) for p in run.stalled_phases}))
                    return _Stop(STALLED, f"{stalled} consecutive commands of phase {phases} "
                                          f"advanced time by less than {self.stall_time:g} "
                                          f"at t = {run.t:.9g}")
            else:
                stalled = 0
                run.stalled_phases.clear()

    def _count_switch(self, run: _RunState, phase: str) -> _Stop | None:
        """Count a switch at ``run.t`` into ``phase``; the chattering stop if the window of the
        last ``chatter_window`` seconds now holds more than ``chatter_switches``."""
        window = run.recent_switches
        window.append((run.t, phase))
        while run.t - window[0][0] >= self.chatter_window:
            window.popleft()
        run.max_window_switches = max(run.max_window_switches, len(window))
        if len(window) <= self.chatter_switches:
            return None
        phases = ", ".join(sorted({repr(p) for _, p in window}))
        return _Stop(CHATTERING, f"{len(window)} switches within {self.chatter_window:g} s of "
                                 f"simulated time (t = {window[0][0]:.9g} to {run.t:.9g}; at most "
                                 f"{self.chatter_switches} allowed), between phases {phases}")

    # -- one command -----------------------------------------------------------------------
    def _hold(self, cmd: Command, run: _RunState, t_final: float,
              tol: float) -> _Stop | None:
        """Integrate under ``cmd`` from ``run.t`` to its end; ``None`` if the loop goes on."""
        t, x = run.t, run.x
        u0 = self._input(cmd, t, x)
        self._append(run, t, x, u0, cmd)
        if not np.all(np.isfinite(u0)):
            return _Stop(NAN, f"input {u0.tolist()} of phase {cmd.phase!r} is not finite at "
                              f"t = {t:.9g}")
        t_end = t_final
        if cmd.until is not None:
            until = cmd.until if isinstance(cmd.until, float) else float(cmd.until)
            if until != until:
                raise ValueError(f"command of phase {cmd.phase!r} has until = NaN")
            # An expired `until` cannot move time backwards: a zero-length command (stall rule).
            t_end = min(max(until, t), t_final)
        if t_end <= t:
            return None
        if not cmd.time_varying and not np.any(u0):
            run.t = t_end  # no drift: nothing moves, and no guard (a function of x) can change
            return None

        guards = []
        for fn in cmd.guards:
            g = float(fn(x))
            sign = 0 if abs(g) <= self.guard_tol or g != g else (1 if g > 0 else -1)
            guards.append(GuardState(fn, sign))
        fun = self._rhs(cmd, u0)
        solver = None
        try:
            solver = DOP853(fun, t, x, t_end, max_step=self.max_step, rtol=self.rtol,
                            atol=self.atol)
            return self._integrate(solver, cmd, guards, run, t_end,
                                   tol if cmd.is_feedback else None)
        except _NonFinite as exc:
            return _Stop(NAN, f"non-finite {exc.what} at t = {exc.t:.9g} in phase "
                              f"{cmd.phase!r}")
        finally:
            if solver is not None:
                run.n_fev += solver.nfev

    def _integrate(self, solver: DOP853, cmd: Command, guards: list[GuardState],
                   run: _RunState, t_end: float, tol: float | None) -> _Stop | None:
        """Step until the command ends; ``run`` holds the last accepted (or located) state.

        ``tol``: locate convergence inside the command (feedback commands), else ``None``.
        """
        n_tiny = 0
        while True:
            message = solver.step()
            if solver.status == "failed":
                return self._crawl_stop(cmd, run, f"integrator failed: {message}")
            run.n_steps += 1
            ta, tb = solver.t_old, solver.t
            yb = solver.y
            if not np.all(np.isfinite(yb)):
                return _Stop(NAN, f"state became non-finite after t = {ta:.9g} in phase "
                                  f"{cmd.phase!r}")
            # Steps at the resolution of t mean a singular velocity (tan(phi) at phi = pi/2):
            # stop at once instead of crawling on rounding noise for tens of thousands of steps.
            n_tiny = n_tiny + 1 if tb - ta < _TINY_STEP * max(1.0, abs(tb)) else 0
            if n_tiny >= _MAX_TINY_STEPS and solver.status != "finished":
                run.t, run.x = tb, yb.copy()
                return self._crawl_stop(cmd, run, f"{n_tiny} steps shorter than "
                                                  f"{_TINY_STEP:g} s")
            event, dense = locate(solver, guards, ta, tb, yb, self.system, self.guard_tol,
                                  self.divergence_bound, tol)
            if self.sample_dt is not None:
                if dense is None:
                    dense = solver.dense_output()
                self._append_grid(run, dense, ta, tb if event is None else event.t, cmd)
            if event is not None:
                if dense is None:
                    dense = solver.dense_output()
                run.t, run.x = event.t, np.asarray(dense(event.t), dtype=float)
                return self._event_stop(event, run, cmd)
            run.t, run.x = tb, yb.copy()
            if solver.status == "finished":
                # The end is the command's own float (``until``), whatever the stepper did.
                run.t = t_end
                return None
            if self.record_steps:
                self._append(run, tb, run.x, self._input(cmd, tb, run.x), cmd)

    def _rhs(self, cmd: Command, u0: np.ndarray) -> Callable[[float, np.ndarray], np.ndarray]:
        G = self.system.G
        if cmd.time_varying:
            law = cmd.input  # u(t) ignores the state; a feedback k(t, x) uses it
            what = "feedback input" if cmd.is_feedback else "input"

            def fun(t: float, y: np.ndarray) -> np.ndarray:
                u = law(t, y)
                if not np.all(np.isfinite(u)):
                    raise _NonFinite(t, f"{what} {u.tolist()} at x = {y.tolist()}")
                f = G(y) @ u
                if not np.all(np.isfinite(f)):
                    raise _NonFinite(t, f"velocity G(x) u = {f.tolist()} at x = {y.tolist()}")
                return f
        else:
            u = u0

            def fun(t: float, y: np.ndarray) -> np.ndarray:
                f = G(y) @ u
                if not np.all(np.isfinite(f)):
                    raise _NonFinite(t, f"velocity G(x) u = {f.tolist()} at x = {y.tolist()}")
                return f

        return fun

    def _input(self, cmd: Command, t: float, x: np.ndarray) -> np.ndarray:
        u = cmd.input(t, x)
        if u.shape != (self.system.m,):
            raise ValueError(
                f"{self.system.name}: command of phase {cmd.phase!r} gives an input of shape "
                f"{u.shape}; expected {self.system.m} components "
                f"({', '.join(self.system.input_names)})"
            )
        return u

    # -- ends of a command (located by envs.kinematic_events) ------------------------------
    def _crawl_stop(self, cmd: Command, run: _RunState, what: str) -> _Stop:
        """The integrator cannot go on from ``run.x``: a singular boundary or an instability."""
        margin = self.system.margin(run.x)
        if margin < _NEAR_BOUNDARY:
            return _Stop(LEFT_DOMAIN, self._domain_reason(run.x, run.t, cmd) +
                         f"; the velocity is singular there ({what} at margin {margin:.3g})")
        return _Stop(SIMULATOR_INSTABILITY, f"{what} at t = {run.t:.12g} in phase "
                                            f"{cmd.phase!r}, x = {run.x.tolist()}")

    def _event_stop(self, event: Event, run: _RunState, cmd: Command) -> _Stop | None:
        if event.kind == "guard":
            run.builder.switch_times.append(event.t)
            return None
        if event.kind == "domain":
            return _Stop(LEFT_DOMAIN, self._domain_reason(run.x, run.t, cmd))
        if event.kind == "converged":
            err = float(np.linalg.norm(run.x - self.system.set_point))
            tol = run.builder.meta["tol"]
            return _Stop(CONVERGED, f"||x - x_set|| = {err:.3g} <= tol = {tol:g} at t = "
                                    f"{run.t:.6g} (inside the feedback of phase {cmd.phase!r})")
        norm = float(np.linalg.norm(run.x))
        return _Stop(DIVERGED, f"||x|| = {norm:.6g} reached divergence_bound = "
                               f"{self.divergence_bound:g} at t = {run.t:.9g} in phase "
                               f"{cmd.phase!r}")

    def _domain_reason(self, x: np.ndarray, t: float, cmd: Command) -> str:
        sys = self.system
        subs = dict(zip(sys.symbols, (float(v) for v in x)))
        values = [float(sp.N(c.expr.subs(subs))) for c in sys.domain]
        k = int(np.argmin(values))
        c = sys.domain[k]
        return (f"left the domain at t = {t:.15g} in phase {cmd.phase!r}: {c.reason} "
                f"(needs {sp.sstr(c.expr)} > 0) at x = {np.round(x, 12).tolist()}")

    # -- recording -------------------------------------------------------------------------
    def _append(self, run: _RunState, t: float, x: np.ndarray, u: np.ndarray,
                cmd: Command) -> None:
        run.builder.append(t, x, u, cmd.phase, cmd.diagnostics_at(t, x))
        run.last_sample_t = t

    def _append_grid(self, run: _RunState, dense: Callable, ta: float, t_stop: float,
                     cmd: Command) -> None:
        """Samples on the grid ``t0 + k sample_dt`` strictly inside ``(ta, t_stop)``."""
        dt = self.sample_dt
        t0 = run.t0
        k0 = math.floor((ta - t0) / dt) + 1
        k1 = math.ceil((t_stop - t0) / dt) - 1
        for k in range(max(k0, 0), k1 + 1):
            tk = t0 + k * dt
            if ta < tk < t_stop and tk > run.last_sample_t:
                xk = np.asarray(dense(tk), dtype=float)
                self._append(run, tk, xk, self._input(cmd, tk, xk), cmd)

    def _append_final(self, run: _RunState) -> None:
        if run.t == run.last_sample_t:
            return  # the last sample (a command start) already holds this state
        cmd = run.last_command
        if cmd is None:
            run.builder.append(run.t, run.x, np.zeros(self.system.m), "", {})
        else:
            try:
                u = np.asarray(cmd.input(run.t, run.x), dtype=float)
                diagnostics = cmd.diagnostics_at(run.t, run.x)
            except ControllerFailure:
                # A feedback that failed along its command has no input at the state kept.
                u, diagnostics = np.full(self.system.m, np.nan), cmd.diagnostics
            run.builder.append(run.t, run.x, u, cmd.phase, diagnostics)
        run.last_sample_t = run.t


def _positive(name: str, value: float, allow_zero: bool = False) -> None:
    knobs.number(name, value, knobs.Range(lo=0.0, lo_open=not allow_zero, finite=False))
