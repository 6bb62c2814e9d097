"""One run of a sweep: its configuration (:class:`SweepConfig`) and :func:`run_one`, which draws
the run's perturbation, builds and runs the scenario and returns its row of the results table.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Sequence

from envs.angles import wrap_angle
from envs.control import CONTROL_TIMESTEP
from experiments.sweep_table import COLUMNS, SweepError

__all__ = ["SweepConfig", "RECORD_CHOICES", "BACKENDS", "PROGRESSING", "STALLED",
           "ERROR", "WALL_TIMEOUT", "CRASHED", "run_one", "failed_row", "spec_errors",
           "timeout_progress"]

RECORD_CHOICES = ("none", "failures", "all")
BACKENDS = ("local", "ray")

# Sweep-level statuses (next to the runner's, envs.trajectory.STATUSES).
ERROR, WALL_TIMEOUT, CRASHED = "error", "wall_timeout", "crashed"

# The ``progress`` of a timeout row: the error still decreasing at the end, or not.
PROGRESSING, STALLED = "progressing", "stalled"
PROGRESS_WINDOW = 0.25
"""The last part of a run that :func:`timeout_progress` looks at (a fraction of the horizon)."""
PROGRESS_FACTOR = 0.9
"""A timeout is ``progressing`` when its final error is below this fraction of the smallest
error over the window before the last one."""


def parking_ball(system: str) -> float:
    """The radius of the largest ball ``||x|| <= r`` inside the parking box of ``system``
    (every position within ``parking_tolerance.position``, every angle within ``.angle``):
    the rollout tolerance of a physics sweep's and an atlas's runs, so that a run that
    converges is parked."""
    from envs import systems

    tol = systems.get(system).parking_tolerance
    return float(min(tol.position, tol.angle))


@dataclass(frozen=True)
class SweepConfig:
    """What a sweep runs (everything that decides its rows).

    Attributes:
        system, controller: catalogue and registry names.
        case: a thesis or parking case (``None``: the system's first named start).
        family, strength: the perturbation family and its strength
            (``experiments.perturbations.FAMILIES`` / ``STRENGTHS``).
        magnitude: the perturbation magnitude (``None``: ``strength``'s; see
            ``experiments.perturbations.ranges_at``); when given, ``strength`` is ignored.
        n: number of runs; seed: the sweep seed (run ``i`` uses ``run_seed(seed, i)``).
        env: ``"mujoco"`` or ``"kinematic"``.
        t_final: horizon [s] (``None``: the vehicle's ``default_horizon``,
            ``envs.vehicles``; the scenario default for a system without one); tol: convergence tolerance
            (``None``: on MuJoCo the :func:`parking_ball` of the system, so that a run stops
            as ``converged`` only where it is parked; on the ideal model the backend default).
        params: controller parameters.
        record: ``none``, ``failures`` or ``all``.
        run_timeout: wall-clock budget of one run [s].
        control_timestep: the control tick of the sampled loop on the kinematic backend [s].
    """

    system: str
    controller: str
    family: str
    n: int
    seed: int
    case: str | None = None
    strength: str = "moderate"
    env: str = "mujoco"
    t_final: float | None = None
    tol: float | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    record: str = "none"
    run_timeout: float = 120.0
    control_timestep: float = CONTROL_TIMESTEP
    magnitude: float | None = None

    @property
    def level(self) -> str | float:
        """What the perturbation is drawn at: the magnitude if given, else the strength."""
        return self.strength if self.magnitude is None else self.magnitude

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = dict(self.params)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SweepConfig":
        """The configuration of a manifest (``sweep.json``); ``control_period``, the key of
        earlier manifests, is read as ``control_timestep``."""
        data = dict(data)
        if "control_period" in data and "control_timestep" not in data:
            data["control_timestep"] = data.pop("control_period")
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise SweepError(f"unknown sweep setting(s) {', '.join(sorted(unknown))}")
        return cls(**dict(data))

    # Settings a resume may change: they do not decide the rows of the runs already done.
    RESUMABLE = ("n", "record", "run_timeout")

    def scenario(self):
        """The unperturbed scenario (``experiments.scenarios.resolve``)."""
        from envs.vehicles import default_horizon
        from experiments import scenarios

        t_final = self.t_final
        if t_final is None:
            t_final = default_horizon(self.system, scenarios.DEFAULT_T_FINAL)
        tol = self.tol
        if tol is None and self.env == "mujoco":
            tol = parking_ball(self.system)
        return scenarios.resolve(self.system, self.case, controller=self.controller,
                                 backend=self.env, t_final=t_final, tol=tol,
                                 params=dict(self.params) or None)

    def validate(self) -> None:
        """Check every name and number; raises :class:`SweepError` naming the valid choices."""
        from experiments import perturbations

        if not (isinstance(self.n, int) and self.n >= 1):
            raise SweepError(f"n must be a positive integer, got {self.n!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise SweepError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.record not in RECORD_CHOICES:
            raise SweepError(f"unknown record choice {self.record!r}; valid: "
                             f"{', '.join(RECORD_CHOICES)}")
        if not (self.run_timeout > 0):
            raise SweepError(f"run_timeout must be a positive number of seconds, got "
                             f"{self.run_timeout!r}")
        try:
            import controllers

            scenario = self.scenario()
            params = controllers.canonical_params(dict(self.params))
            entry = None
            if controllers.is_user_controller(self.system, self.controller):
                from controllers import plugins

                plugins.check_params(self.controller, self.system, params)  # its signature
                valid = params
            else:
                entry = controllers.spec(self.system, self.controller)
                valid = entry.defaults
            unknown = sorted(set(params) - set(valid))
            if unknown:
                raise SweepError(f"unknown parameter(s) {', '.join(unknown)} for "
                                 f"{self.controller!r} on {self.system!r}; valid: "
                                 f"{', '.join(sorted(valid)) or 'none'}")
            if entry is not None:
                entry.check_params(params, self.env)
            perturbations.sample(self.family, self.level, scenario,
                                 perturbations.run_seed(self.seed, 0))
        except ValueError as exc:  # ScenarioError, PerturbationError, unknown names
            raise SweepError(str(exc)) from None


# -- one run --------------------------------------------------------------------------------


class _RunTimeout(BaseException):
    """Raised in a run that exceeds its wall-clock budget. A BaseException, so that no
    ``except Exception`` in an environment or a controller swallows it."""


def spec_errors(system, final_state: Sequence[float] | None) -> tuple[Any, ...]:
    """``parked``, position error, heading error [deg], largest angle error [deg] of a final
    state: the pose criterion (every non-angle state within the system's
    ``parking_tolerance.position``, every angle, modulo 2π, within ``angle_deg``)."""
    import numpy as np

    if final_state is None or any(v is None for v in final_state):
        return None, None, None, None
    x = np.asarray(final_state, dtype=float)
    angles = system.angle_mask
    ref = system.reference_point
    pos = float(np.linalg.norm(x[list(ref.position)])) if ref.position else None
    # angles are judged modulo 2 pi: a vehicle that turned a full circle is parked
    x = np.where(angles, [wrap_angle(float(v)) for v in x], x)
    heading = math.degrees(abs(x[ref.heading])) if ref.heading is not None else None
    max_angle = math.degrees(float(np.max(np.abs(x[angles])))) if angles.any() else None
    tol = system.parking_tolerance
    parked = bool(np.all(np.abs(x[~angles]) <= tol.position)
                  and np.all(np.degrees(np.abs(x[angles])) <= tol.angle_deg))
    return parked, pos, heading, max_angle


def _base_row(config: SweepConfig, index: int, x0: Sequence[float] | None,
              record: Mapping[str, Any] | None) -> dict:
    return {
        "index": index, "system": config.system, "controller": config.controller,
        "case": config.case, "env": config.env, "family": config.family,
        "strength": config.strength if config.magnitude is None else None,
        "magnitude": config.magnitude, "seed": config.seed,
        "x0": None if x0 is None else [float(v) for v in x0],
        "perturbation": None if record is None else dict(record),
    }


def failed_row(config: SweepConfig, index: int, status: str, reason: str,
                x0: Sequence[float] | None = None,
                record: Mapping[str, Any] | None = None) -> dict:
    row = {c: None for c in COLUMNS}
    row.update(_base_row(config, index, x0, record))
    row.update(status=status, reason=reason, n_switches=0, cusps=0, n_samples=0)
    return row


def run_one(config: Mapping[str, Any] | SweepConfig, index: int,
            out: str | os.PathLike | None = None) -> dict:
    """Run ``index`` of a sweep: its row (``COLUMNS``) and, under ``_wall_time``, its
    wall-clock duration. Never raises for a failing run: an exception becomes status
    ``error`` (reason: the exception), exceeding ``run_timeout`` status ``wall_timeout``."""
    import controllers
    import envs
    from experiments import perturbations, runner

    cfg = config if isinstance(config, SweepConfig) else SweepConfig.from_dict(config)
    start, cpu_start = time.perf_counter(), time.process_time()
    x0 = record = None
    expired = []  # set by the alarm: an exception a library made of _RunTimeout is still one

    def alarm(signum: int, frame: Any) -> None:
        expired.append(True)
        raise _RunTimeout()

    timer = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGALRM, alarm) if timer else None
    try:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, float(cfg.run_timeout))
        try:
            base = cfg.scenario()
            pert = perturbations.sample(cfg.family, cfg.level, base,
                                        perturbations.run_seed(cfg.seed, index))
            record = pert.record
            scenario = pert.start(base)
            x0 = scenario.x0
            options = {**dict(scenario.backend_options), **pert.env_options()}
            env = envs.make(scenario.system, scenario.backend, **options)
            pert.apply_to_env(env)
            controller = controllers.make(env, scenario.controller, **dict(scenario.params))
            # the loop is sampled at the physics control tick, or at the configured one on
            # the ideal model
            tick = env.control_timestep if env.backend == "mujoco" else cfg.control_timestep
            controller = pert.wrap(controller, env.system, tick)
            result = runner.run(env, controller, scenario)
        finally:
            if timer:
                signal.setitimer(signal.ITIMER_REAL, 0.0)
        summary = result.summary()
        if cfg.record == "all" or (cfg.record == "failures" and result.status != "converged"):
            summary["recording"] = _record(result, env, scenario, out, index)
        row = _row_from_summary(cfg, index, x0, record, summary, env.system)
        if row["status"] == "timeout":
            row["progress"] = timeout_progress(result.trajectory, env.system)
    except _RunTimeout:
        row = failed_row(cfg, index, WALL_TIMEOUT,
                          f"run exceeded its wall-clock budget of {cfg.run_timeout} s", x0, record)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, the sweep goes on
        where = traceback.extract_tb(exc.__traceback__)[-1]
        if expired:  # e.g. an import interrupted by the alarm fails as ImportError
            row = failed_row(cfg, index, WALL_TIMEOUT,
                              f"run exceeded its wall-clock budget of {cfg.run_timeout} s "
                              f"(then {type(exc).__name__}: {exc})", x0, record)
        else:
            row = failed_row(cfg, index, ERROR,
                              f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:"
                              f"{where.lineno})", x0, record)
    finally:
        if timer:
            signal.signal(signal.SIGALRM, previous)
    row["_wall_time"] = time.perf_counter() - start
    row["_cpu_time"] = time.process_time() - cpu_start
    return row


def _record(result, env, scenario, out, index: int) -> str | None:
    """Write the run's ``.rrd`` (``experiments.recording``) after the fact; the recorder
    logs everything once the rollout has returned anyway, so this is the same file."""
    if out is None:
        return None
    from experiments.recording import Recorder

    rel = Path("runs") / f"run_{index:05d}.rrd"
    recorder = Recorder(Path(out) / rel)
    try:
        recorder.begin(env, scenario)
        recorder.log_run(result.trajectory, result.summary())
    finally:
        recorder.close(result.trajectory)
    return str(rel)


def _row_from_summary(cfg: SweepConfig, index: int, x0, record, s: Mapping[str, Any],
                      system) -> dict:
    parked, pos, heading, max_angle = spec_errors(system, s.get("final_state"))
    row = {c: None for c in COLUMNS}
    row.update(_base_row(cfg, index, x0, record))
    row.update(
        status=s["status"], reason=s["reason"], parked=parked, position_error=pos,
        heading_error_deg=heading, max_angle_error_deg=max_angle,
        **{k: s.get(k) for k in ("final_error", "final_error_per_state", "final_state",
                                 "t_converged", "n_switches", "cusps", "path_length", "effort",
                                 "max_slip", "slip_rms", "interception_error_max", "sim_time",
                                 "n_samples", "recording")})
    return row


def timeout_progress(trajectory, system) -> str | None:
    """Whether a run that timed out was still approaching the set point: ``progressing`` when
    the final error is below :data:`PROGRESS_FACTOR` times the smallest error over the window
    of :data:`PROGRESS_WINDOW` of the run before the last one, else ``stalled`` (``None``
    without samples). The error is ``||x||`` with angles modulo 2π, as the pose criterion
    judges them (:func:`spec_errors`): slow and stuck runs are told apart, both fail."""
    import numpy as np

    t = np.asarray(trajectory.t, dtype=float)
    if len(t) < 2 or not t[-1] > t[0]:
        return None
    x = np.asarray(trajectory.x, dtype=float)
    angles = system.angle_mask
    x = np.where(angles, np.remainder(x + math.pi, 2.0 * math.pi) - math.pi, x)
    err = np.linalg.norm(x, axis=1)
    span = t[-1] - t[0]
    lo, hi = t[-1] - 2.0 * PROGRESS_WINDOW * span, t[-1] - PROGRESS_WINDOW * span
    before = err[(t >= lo) & (t <= hi)]
    if not before.size or not np.isfinite(err[-1]):
        return STALLED
    return PROGRESSING if err[-1] < PROGRESS_FACTOR * float(np.min(before)) else STALLED
