"""The closed loop of one experiment: environment × controller → trajectory + metrics.

``run(env, controller, scenario)`` is the same for the ideal model (``envs.kinematic``) and for
MuJoCo (``envs.physics``): it checks the start, calls ``env.rollout`` and measures the
trajectory. Whatever happens — a start outside the domain, a controller that gives up, a
simulator that blows up, Ctrl-C — it returns a :class:`Result` with a status and a reason, and
a recording (if asked for) is finalised.

``build(scenario)`` makes the environment and the controller a scenario names, so that
``execute(scenario)`` is the whole experiment in one call.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from envs import Env, systems
from envs import trajectory as status_codes
from envs.sensing import estimation_errors
from envs.control import Controller, ControllerFailure
from envs.drift_free import DomainError, DriftFreeSystem
from envs.trajectory import Trajectory, TrajectoryBuilder
from experiments.run_monitor import RunMonitor
from experiments.scenarios import Scenario

if TYPE_CHECKING:
    from experiments.recording import Recorder

__all__ = ["Result", "Metrics", "BuildError", "run", "build", "execute", "measure"]

# Speeds below this [m/s] count as standing still when counting cusps (turning in place,
# the physics backend's servo noise around zero speed).
_STANDSTILL = 1e-6


@dataclass
class Metrics:
    """What a run achieved (thesis quantities and physical ones).

    Attributes:
        final_error: ``||x_final - x_set||`` (Euclidean, all states).
        final_error_per_state: ``|x_final - x_set|`` per state, by state name.
        t_converged: first time after which ``||x - x_set|| <= tol`` holds to the end of the run
            (``None`` if the run did not end inside the tolerance).
        n_switches: changes of the strategy phase.
        cusps: reversals of the reference point's forward speed (direction reversals).
        path_length: length of the reference point's sampled path [m] (``None`` if the system
            has no position states); a chord sum, so a lower bound between sparse samples.
        effort: ``∫ ||u||² dt`` with ``u`` held from each sample to the next.
        max_slip, slip_rms: largest and RMS wheel slip speed [m/s] (physics; ``None`` on the
            ideal model, which rolls without slip by construction).
        interception_error_max: largest ``interception_error`` diagnostic (trajectory
            interception, thesis Ch. 4), else ``None``.
        sim_time: simulated duration [s].
    """

    final_error: float
    final_error_per_state: dict[str, float]
    t_converged: float | None
    n_switches: int
    cusps: int
    path_length: float | None
    effort: float
    max_slip: float | None
    slip_rms: float | None
    interception_error_max: float | None
    sim_time: float


@dataclass
class Result:
    """One run: the scenario, the trajectory (time series), metrics, status and reason.

    ``trajectory`` holds ``t, x, u, phase, diagnostics`` and the backend's channels; it is
    empty (no samples) when the run could not start (status ``bad_input``).
    """

    scenario: Scenario
    status: str
    reason: str
    trajectory: Trajectory
    metrics: Metrics
    wall_time: float
    recording: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def final_state(self) -> list[float] | None:
        if len(self.trajectory) == 0:
            return None
        return [float(v) for v in self.trajectory.x_final]

    def summary(self) -> dict:
        """The JSON object of ``nhpark run --json`` (README.md, docs/architecture.md "CLI")."""
        m, s = self.metrics, self.scenario
        return {
            "status": self.status,
            "reason": self.reason,
            "system": s.system,
            "controller": s.controller,
            "params": _jsonable(dict(s.params)),
            "env": s.backend,
            "case": s.case,
            "x0": list(s.x0),
            "tol": s.tol,
            "final_state": _jsonable(self.final_state),
            "final_error": _jsonable(m.final_error),
            "final_error_per_state": _jsonable(m.final_error_per_state),
            "t_converged": m.t_converged,
            "n_switches": m.n_switches,
            "cusps": m.cusps,
            "path_length": _jsonable(m.path_length),
            "effort": _jsonable(m.effort),
            "max_slip": _jsonable(m.max_slip),
            "slip_rms": _jsonable(m.slip_rms),
            "interception_error_max": _jsonable(m.interception_error_max),
            "wall_time": self.wall_time,
            "sim_time": m.sim_time,
            "n_samples": len(self.trajectory),
            "recording": self.recording,
            "sensing": _jsonable(self.sensing),
            "scene": _jsonable(self.trajectory.meta.get("scene", {}).get("scene", "open")),
            "collisions": _jsonable(self.trajectory.meta.get("scene", {}).get("collisions")),
            "min_clearance": _jsonable(self.trajectory.meta.get("scene", {}).get("min_clearance")),
            "recording_error": self.extra.get("recording_error"),
        }

    @property
    def sensing(self) -> dict | None:
        """What the controller saw, when it was an estimate (``envs.sensing``): the mode, the
        sensor model, the fixes used and rejected, and the estimation errors of the run."""
        meta = self.trajectory.meta.get("sensing")
        if meta is None:
            return None
        errors = estimation_errors(self.trajectory, systems.get(self.scenario.system))
        return {**meta, **(errors or {})}


def _jsonable(value: Any) -> Any:
    """Non-finite floats become ``None`` (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


# -- metrics -----------------------------------------------------------------------------


def _time_to_tolerance(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    outside = np.flatnonzero(~(err <= tol))
    if len(err) == 0 or (len(outside) and outside[-1] == len(err) - 1):
        return None
    return float(t[0] if len(outside) == 0 else t[outside[-1] + 1])


def _forward_speed(system: DriftFreeSystem, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Signed speed of the reference point along its heading, ``cos θ ẋ + sin θ ẏ`` with
    ``ẋ = G(x) u`` (thesis model); without a heading, the speed along the previous direction
    of motion is not defined, so the velocity vectors are returned for the caller."""
    ref = system.reference_point
    v = np.einsum("kij,kj->ki", system.G_batch(x), u) if len(x) else np.zeros((0, system.n))
    if ref.heading is None or len(ref.position) != 2:
        return v[:, list(ref.position)] if ref.position else np.zeros((len(x), 0))
    th = x[:, ref.heading]
    return np.cos(th) * v[:, ref.position[0]] + np.sin(th) * v[:, ref.position[1]]


def _count_cusps(system: DriftFreeSystem, x: np.ndarray, u: np.ndarray) -> int:
    """Direction reversals of the reference point: sign changes of its forward speed over the
    samples where it moves (vehicles), or successive motions with opposite velocity
    directions (systems without a heading). Standing still in between (a turn in place)
    does not hide a reversal."""
    finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(u), axis=1)
    x, u = x[finite], u[finite]
    speed = _forward_speed(system, x, u)
    if speed.ndim == 1:
        moving = speed[np.abs(speed) > _STANDSTILL]
        return int(np.count_nonzero(np.diff(np.sign(moving)) != 0))
    if speed.shape[1] == 0:
        return 0
    norms = np.linalg.norm(speed, axis=1)
    moving = speed[norms > _STANDSTILL]
    if len(moving) < 2:
        return 0
    return int(np.count_nonzero(np.einsum("ij,ij->i", moving[1:], moving[:-1]) < 0))


def _path_length(system: DriftFreeSystem, x: np.ndarray) -> float | None:
    ref = system.reference_point
    if not ref.position or len(x) == 0:
        return None
    p = x[:, list(ref.position)]
    p = p[np.all(np.isfinite(p), axis=1)]
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _effort(t: np.ndarray, u: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(np.sum(u[:-1] ** 2, axis=1) * np.diff(t)))


def measure(traj: Trajectory, system: DriftFreeSystem, tol: float) -> Metrics:
    """The metrics of a trajectory (definitions in :class:`Metrics`)."""
    t, x, u = traj.t, traj.x, traj.u
    names = system.state_names
    if len(t):
        dx = x - system.set_point
        err = np.linalg.norm(dx, axis=1)
        final_error = float(err[-1])
        per_state = {n: float(abs(v)) for n, v in zip(names, dx[-1])}
        t_conv = _time_to_tolerance(t, err, tol)
        sim_time = float(t[-1] - t[0])
    else:
        final_error, per_state, t_conv, sim_time = math.nan, {n: math.nan for n in names}, None, 0.0
    slip = traj.slip_speeds()
    if slip is not None and slip.size:
        finite = slip[np.isfinite(slip)]
        max_slip = float(finite.max()) if finite.size else math.nan
        slip_rms = float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan
    else:
        max_slip = slip_rms = None
    ie = traj.diagnostics.get("interception_error")
    ie_max = None
    if ie is not None and np.any(np.isfinite(ie)):
        ie_max = float(np.nanmax(np.abs(ie)))
    return Metrics(
        final_error=final_error,
        final_error_per_state=per_state,
        t_converged=t_conv,
        n_switches=len(traj.phase_changes()),
        cusps=_count_cusps(system, x, u) if len(t) else 0,
        path_length=_path_length(system, x),
        effort=_effort(t, u),
        max_slip=max_slip,
        slip_rms=slip_rms,
        interception_error_max=ie_max,
        sim_time=sim_time,
    )


# -- the run -----------------------------------------------------------------------------


def _empty(system: DriftFreeSystem, backend: str, status: str, reason: str) -> Trajectory:
    return TrajectoryBuilder(system.name, backend, system.n, system.m).finish(status, reason)


def _classify(exc: BaseException) -> tuple[str, str] | None:
    """Status and reason for an exception out of a rollout, ``None`` for a programming error."""
    if isinstance(exc, KeyboardInterrupt):
        return status_codes.INTERRUPTED, "interrupted by the user (KeyboardInterrupt)"
    if isinstance(exc, ControllerFailure):
        return status_codes.CONTROLLER_FAILURE, f"controller failure: {exc}"
    if isinstance(exc, FloatingPointError):
        return status_codes.NAN, f"floating-point error: {exc}"
    if isinstance(exc, ValueError):
        # The start passed the model's domain check, so the env (physical joint limits) or
        # the controller's reset (a start outside its region) rejected it.
        return status_codes.BAD_INPUT, f"start rejected: {exc}"
    # dm_control's PhysicsError (MuJoCo warnings: bad QACC, contact overflow) and MuJoCo's own
    # fatal errors, recognised by name so that the ideal model never imports dm_control.
    if type(exc).__name__ in ("PhysicsError", "FatalError"):
        return status_codes.SIMULATOR_INSTABILITY, f"simulator instability: {exc}"
    return None


def run(
    env: Env,
    controller: Controller,
    scenario: Scenario,
    recorder: Recorder | None = None,
    monitor: RunMonitor | None = None,
) -> Result:
    """Park ``scenario.x0`` with ``controller`` in ``env`` and measure the run.

    The same for both backends: ``env.rollout(controller, x0, t_final, tol)`` returns a
    :class:`~envs.trajectory.Trajectory` whose status the result reports. A start that is not a
    valid state (wrong length, NaN, outside the domain — ``DomainError``/``ValueError``) gives
    status ``bad_input`` without running. Exceptions out of the rollout that name a
    physical cause become statuses (controller failure, simulator instability, interruption);
    others propagate after the recorder is closed. With a ``recorder``, the run is logged to it
    (series in columns) and the recording is finalised in every case; a recording that
    cannot be written (a full disk) never costs the result: the summary then holds
    ``recording: None`` and the failure in ``recording_error``. ``monitor`` is passed to
    ``env.rollout`` (progress, wall-clock budget: :mod:`experiments.run_monitor`).
    """
    system: DriftFreeSystem = env.system
    backend = env.backend
    traj: Trajectory | None = None
    wall = 0.0
    failed: list[str] = []  # why the recording failed, if it did

    def recording(step: Callable[..., Any], *args: Any) -> None:
        """One recorder call; a failure to write ends the recording, not the run."""
        if recorder is None or failed:
            return
        try:
            step(*args)
        except Exception as exc:  # noqa: BLE001 - rerun's and the OS's errors alike
            failed.append(_one_line(exc))

    try:
        recording(recorder.begin if recorder else None, env, scenario)
        try:
            x0 = system.check_state(scenario.x0, "x0")
        except (DomainError, ValueError) as exc:
            traj = _empty(system, backend, status_codes.BAD_INPUT, str(exc))
        else:
            start = time.perf_counter()
            watch = monitor
            if recorder is not None and not failed:  # stream the samples as they come
                if monitor is None:
                    watch = recorder
                else:
                    monitor.sink = recorder
            extra = {} if watch is None else {"monitor": watch}
            try:
                traj = env.rollout(controller, x0, scenario.t_final, tol=scenario.tol, **extra)
            except BaseException as exc:
                classified = _classify(exc)
                if classified is None:
                    raise
                traj = _empty(system, backend, *classified)
                if isinstance(exc, KeyboardInterrupt) and recorder is not None:
                    recording(recorder.note,
                              "interrupted before the rollout returned; no samples kept")
            finally:
                wall = time.perf_counter() - start
        metrics = measure(traj, system, scenario.tol)
        result = Result(scenario, traj.status, traj.reason, traj, metrics, wall)
        if recorder is not None:
            recording(recorder.log_run, traj, result.summary())
            recording(recorder.close, traj)
            if failed:
                result.extra["recording_error"] = (f"recording {recorder.path} failed: "
                                                   f"{failed[0]}")
            else:
                result.recording = str(recorder.path)
        return result
    finally:
        if recorder is not None:
            try:
                recorder.close(traj)
            except Exception:  # noqa: BLE001 - already reported through `failed`
                pass


def _one_line(exc: BaseException) -> str:
    text = (getattr(exc, "strerror", None) or str(exc)).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0] if text else 'no message'}"


class BuildError(ValueError):
    """A scenario whose environment or controller cannot be built (an unknown environment
    option or controller parameter); the message names the valid choices."""


def build(scenario: Scenario) -> tuple[Env, Controller]:
    """The environment and the controller a scenario names (``envs.make``,
    ``controllers.make``, which takes the backend's defaults from the environment: the
    sampled-loop ones on the physics backend). :class:`BuildError` names what is wrong."""
    import controllers
    import envs

    try:
        env = envs.make(scenario.system, scenario.backend, **dict(scenario.backend_options))
        controller = controllers.make(env, scenario.controller, **dict(scenario.params))
    except (ValueError, KeyError, TypeError) as exc:
        raise BuildError(str(exc).strip('"')) from None
    return env, controller


def execute(scenario: Scenario, record: str | Path | None = None,
            max_wall: float | None = None, progress: bool = False) -> Result:
    """Build and run a scenario, recording it to ``record`` (an ``.rrd`` path) if given;
    :class:`BuildError` if it cannot be built. ``max_wall``: end the run with status
    ``wall_limit`` after that many seconds of wall time; ``progress``: progress lines on
    stderr for a run longer than a few seconds (:mod:`experiments.run_monitor`)."""
    env, controller = build(scenario)
    recorder = None
    if record is not None:
        from experiments.recording import Recorder

        recorder = Recorder(record)
    monitor = None
    if max_wall is not None or progress:
        monitor = RunMonitor(env.system.set_point, max_wall=max_wall, progress=progress)
    return run(env, controller, scenario, recorder=recorder, monitor=monitor)
