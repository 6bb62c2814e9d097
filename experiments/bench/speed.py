"""Speed and memory of the MuJoCo vehicles' closed loop (``nhpark bench``, "Speed").

:func:`speed_figures` times bare ``mujoco.mj_step`` against the closed loop, the recorded run
and a replay of the controller's inputs over the same physics steps; :func:`ideal_runs_per_second`
counts ideal-model runs; :func:`peak_memory` measures a long recorded physics run.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import os
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["SPEED_CONTROLLERS", "Replay", "Slalom", "speed_figures", "ideal_runs_per_second",
           "peak_memory"]

SPEED_CONTROLLERS = {
    "unicycle": "interception",      # thesis §4.6.1
    "fwd_car": "guiding-parallel",   # thesis §2.6.2, the car's parallel-parking strategy
    "trailer_robot": "guiding",      # thesis §3.6.3
    "fire_truck": "guiding",         # thesis §3.6.2
}
"""The thesis controller of each vehicle's closed-loop speed figure (parallel-parking start,
no convergence stop): one that keeps driving on MuJoCo for most of the 30 s horizon. The run
ends earlier if the controller gives up (the figures are then over the steps it made)."""


# -- controllers used only for timing -----------------------------------------------------


class Replay:
    """Plays back the commands (input, phase, diagnostics) of a recorded trajectory, one per
    control tick: the closed loop with the controller's own arithmetic taken out. After the
    last one it raises ``ControllerFailure``, so a replayed run ends where the recorded one
    did (give the same horizon)."""

    def __init__(self, trajectory: Any) -> None:
        from envs.control import Command, ControllerFailure

        self._failure = ControllerFailure
        diag = trajectory.diagnostics
        self.n_commands = trajectory.n_commands
        self.commands = []
        for k in range(min(self.n_commands, len(trajectory))):
            d = {name: float(v[k]) for name, v in diag.items() if math.isfinite(v[k])}
            self.commands.append(Command(np.array(trajectory.u[k]), phase=trajectory.phase[k],
                                         diagnostics=d))
        self.k = 0

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        self.k = 0

    def __call__(self, t: float, x: np.ndarray) -> Any:
        if self.k >= len(self.commands):
            raise self._failure(f"replay: the recorded run had {self.n_commands} commands")
        cmd = self.commands[self.k]
        self.k += 1
        return cmd


# Which input of each vehicle is its driving speed (the others turn or steer).
class Slalom:
    """Open-loop driving for the memory run: forward at constant speed while every turning or
    steering rate goes +a, -a, -a, +a over 1 s each, so that headings and steering angles
    return to their start every 4 s and stay in every model's domain (forwards only: a
    trailer pushed backwards jackknifes). Each second is a phase and carries a diagnostic, as
    a feedback's commands do."""

    def __init__(self, vehicle: str, m: int, speed: float = 0.4, rate: float = 0.3) -> None:
        from envs.vehicles import vehicle_class

        self.i_speed, self.m = vehicle_class(vehicle).speed_input, m
        self.speed, self.rate = speed, rate

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        pass

    def __call__(self, t: float, x: np.ndarray) -> Any:
        from envs.control import Command

        second = int(t + 1e-9)
        turn = self.rate * (1.0, -1.0, -1.0, 1.0)[second % 4]
        u = np.full(self.m, turn)
        u[self.i_speed] = self.speed
        return Command(u, phase=f"s{second % 4}", diagnostics={"V": 0.5 * float(x @ x)})


# -- speed -------------------------------------------------------------------------------


def speed_figures(vehicle: str, horizon: float = 30.0, repeats: int = 5,
                  make_env: Callable[[str], Any] | None = None,
                  tmp_dir: str | Path | None = None) -> dict:
    """Bare, closed-loop and recorded speeds of ``vehicle`` over the same physics steps.

    The closed loop is ``SPEED_CONTROLLERS[vehicle]`` from the parallel-parking start for at
    most ``horizon`` simulated seconds at the default rates (2 ms timestep, 10 ms control),
    with no convergence stop (tolerance -1), so every repetition simulates the same steps:
    those of settling on the wheels (``settle_time``) and of the control ticks (fewer than
    ``horizon`` allows if the controller gives up earlier). Bare stepping is ``mujoco.mj_step``
    over that many steps on the same model, from the same start, with the actuators driving.

    Each repetition times, in this order, with a bare block before and after each: the rollout
    (``env.rollout``), the recorded run (``runner.run`` with a ``Recorder``: rollout, metrics,
    ``.rrd`` file) and the recorded run with the controller replaced by a :class:`Replay` of
    its inputs (the plain dm_control loop is ``experiments/bench/env_overhead.py``). A ratio is a run's time over the mean of its two neighbouring bare blocks
    (so that a change of the machine's load between repetitions cancels) and the reported
    ratio is the median over the repetitions; the speeds are from the fastest repetition.
    The metrics (``runner.measure``) and the recorder alone are timed on the reference run;
    ``per_tick_us`` splits a tick of the recorded run into physics, the rollout's own loop,
    controller, recorder and metrics (:func:`_per_tick`), and ``floor_over_bare`` is the
    ratio those imply for a controller that cost nothing (the testbed's floor).

    ``make_env(name)`` builds the environment (default ``envs.make(name, "mujoco")``).
    """
    import mujoco

    import controllers
    import envs
    from experiments import runner, scenarios
    from experiments.recording import Recorder

    make_env = make_env or (lambda name: envs.make(name, "mujoco"))
    env = make_env(vehicle)
    scenario = dataclasses.replace(
        scenarios.parking(vehicle, "parallel", controller=SPEED_CONTROLLERS[vehicle],
                          backend="mujoco", t_final=horizon), tol=-1.0)

    def controller() -> Any:
        # as runner.build does: the entry's sampled-loop defaults on MuJoCo
        return controllers.make(env, scenario.controller, **dict(scenario.params))

    reference, controls = _capture_controls(env, controller(), scenario)
    traj = reference.trajectory
    ticks = traj.n_commands
    steps = len(controls) * env.n_sub_steps
    replay = Replay(traj)
    phys = env.physics
    model, data = phys.model.ptr, phys.data.ptr
    n_sub = env.n_sub_steps
    tmp = tempfile.TemporaryDirectory(dir=tmp_dir)
    counter = iter(range(10**9))

    def bare() -> tuple[float, float]:
        env.task.x0 = np.asarray(scenario.x0, dtype=float)
        env.environment.reset()  # placed at x0, before settling: the closed loop's first step
        ctrl, act = data.ctrl, data.act
        step = mujoco.mj_step

        def loop() -> None:
            for c, a in controls:
                ctrl[:] = c
                act[:] = a
                step(model, data, n_sub)
        return _timed_call(loop)

    def rollout() -> tuple[float, float]:
        ctl = controller()
        return _timed_call(lambda: env.rollout(ctl, scenario.x0, scenario.t_final,
                                               tol=scenario.tol))

    def recorded(ctl: Any = None) -> tuple[float, float]:
        ctl = ctl if ctl is not None else controller()
        path = Path(tmp.name) / f"{vehicle}-{next(counter)}.rrd"
        out = _timed_call(lambda: runner.run(env, ctl, scenario, recorder=Recorder(path)))
        path.unlink()
        return out

    def replayed() -> tuple[float, float]:
        replay.reset(np.asarray(scenario.x0))
        return recorded(replay)

    kinds = {"closed": rollout, "recorded": recorded, "replay_recorded": replayed}
    wall: dict[str, list[float]] = {k: [] for k in ("bare", *kinds)}
    cpu: dict[str, list[float]] = {k: [] for k in ("bare", *kinds)}
    ratio: dict[str, list[float]] = {k: [] for k in kinds}
    cpu_ratio: dict[str, list[float]] = {k: [] for k in kinds}
    bare_around: dict[str, list[float]] = {k: [] for k in kinds}  # mean of the two neighbours
    try:
        for _ in range(repeats):
            before = bare()
            wall["bare"].append(before[0])
            cpu["bare"].append(before[1])
            for name, fn in kinds.items():
                w, c = fn()
                after = bare()
                wall[name].append(w)
                cpu[name].append(c)
                wall["bare"].append(after[0])
                cpu["bare"].append(after[1])
                ratio[name].append(w / (0.5 * (before[0] + after[0])))
                bare_around[name].append(0.5 * (before[0] + after[0]))
                cpu_ratio[name].append(c / (0.5 * (before[1] + after[1])))
                before = after
        metrics_s = min(_timed_call(lambda: runner.measure(traj, env.system, scenario.tol))[0]
                        for _ in range(3))
        recorder_s = min(_recorder_time(env, scenario, reference, Path(tmp.name) / f"r{k}.rrd")
                         for k in range(3))
        timed_controller = _TimedController(controller())
        env.rollout(timed_controller, scenario.x0, scenario.t_final, tol=scenario.tol)
        size_path = Path(tmp.name) / "size.rrd"
        replay.reset(np.asarray(scenario.x0))
        runner.run(env, replay, scenario, recorder=Recorder(size_path))
        rrd_bytes = size_path.stat().st_size
    finally:
        tmp.cleanup()
    best = {k: min(v) for k, v in wall.items()}
    med = {k: statistics.median(v) for k, v in ratio.items()}
    med_cpu = {k: statistics.median(v) for k, v in cpu_ratio.items()}
    per_tick = 1e6 / ticks
    controller_us = timed_controller.seconds * 1e6 / max(timed_controller.calls, 1)
    breakdown = _per_tick(wall, bare_around, ticks, controller_us, metrics_s * per_tick,
                          recorder_s * per_tick)
    return {
        "vehicle": vehicle,
        "controller": scenario.controller,
        "case": scenario.case,
        "sim_time": float(traj.t_final) if len(traj) else 0.0,
        "status": reference.status,
        "control_ticks": ticks,
        "physics_steps": steps,
        "n_sub_steps": env.n_sub_steps,
        "bare_replays_run": bool(_bare_end_state(env, controls, scenario.x0).tobytes()
                                 == np.asarray(traj.x[-1]).tobytes()),
        "repeats": repeats,
        "bare_steps_per_s": steps / best["bare"],
        "closed_loop_steps_per_s": steps / best["closed"],
        "recorded_steps_per_s": steps / best["recorded"],
        "closed_loop_ticks_per_s": ticks / best["closed"],
        "closed_loop_over_bare": med["recorded"],
        "rollout_over_bare": med["closed"],
        "testbed_over_bare": med["replay_recorded"],
        "cpu_closed_loop_over_bare": med_cpu["recorded"],
        "cpu_rollout_over_bare": med_cpu["closed"],
        "cpu_testbed_over_bare": med_cpu["replay_recorded"],
        "bare_us_per_tick": best["bare"] * per_tick,
        "controller_us_per_tick": controller_us,
        "metrics_us_per_tick": metrics_s * per_tick,
        "recorder_us_per_tick": recorder_s * per_tick,
        "per_tick_us": breakdown,
        "floor_over_bare": 1.0 + (breakdown["env_loop"] + breakdown["recorder"]
                                  + breakdown["metrics"]) / breakdown["physics"],
        "rrd_bytes": rrd_bytes,
        "ratios": {k: [round(v, 4) for v in vals] for k, vals in ratio.items()},
        "wall_times_s": {k: [round(v, 5) for v in vals] for k, vals in wall.items()},
    }


def _per_tick(wall: dict[str, list[float]], bare_around: dict[str, list[float]], ticks: int,
              controller_us: float, metrics_us: float, recorder_us: float) -> dict[str, float]:
    """Where a tick of the recorded closed loop goes [µs]: ``physics`` (bare ``mj_step``, the
    median of the bare blocks), ``env_loop`` (the rollout's own work: the median over the
    repetitions of the rollout minus its neighbouring bare blocks, minus the controller),
    ``controller``, ``recorder`` and ``metrics`` (each timed on its own), and ``other``
    (the recorded run's remainder: the runner and what the timings alone miss, such as the
    caches the controller and the recorder take from the physics)."""
    per = 1e6 / ticks
    physics = statistics.median(wall["bare"]) * per
    rollout = statistics.median(w - b for w, b in zip(wall["closed"], bare_around["closed"]))
    recorded = statistics.median(w - b for w, b in zip(wall["recorded"],
                                                       bare_around["recorded"]))
    env_loop = rollout * per - controller_us
    other = recorded * per - env_loop - controller_us - recorder_us - metrics_us
    return {"physics": physics, "env_loop": env_loop, "controller": controller_us,
            "recorder": recorder_us, "metrics": metrics_us, "other": other}


class _TimedController:
    """A controller's wall time per call (the call and its command's input, as the rollout
    evaluates it), measured around the controller in a run of its own."""

    def __init__(self, controller: Any) -> None:
        self.controller, self.seconds, self.calls = controller, 0.0, 0

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        self.controller.reset(x0, t0)

    def __call__(self, t: float, x: np.ndarray) -> Any:
        start = time.perf_counter()
        try:
            cmd = self.controller(t, x)
            cmd.input(t, x)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1
        return cmd


def _capture_controls(env: Any, controller: Any, scenario: Any
                      ) -> tuple[Any, list[tuple[np.ndarray, np.ndarray]]]:
    """Run the scenario once and keep the actuator controls and activations in force at the
    start of every control tick (settling included): what bare stepping replays, so that it
    steps exactly the closed loop's physics (same contacts, same active constraints)."""
    from experiments import runner
    from experiments.bench.env_overhead import recorded_controls

    with recorded_controls(env) as controls:
        result = runner.run(env, controller, scenario)
    return result, controls


def _bare_end_state(env: Any, controls: Sequence[tuple[np.ndarray, np.ndarray]],
                    x0: Sequence[float]) -> np.ndarray:
    """The measured state after bare stepping through ``controls`` from ``x0`` (equal to the
    closed loop's last sample when bare stepping replays the closed loop's physics)."""
    import mujoco

    phys = env.physics
    env.task.x0 = np.asarray(x0, dtype=float)
    env.environment.reset()
    data = phys.data.ptr
    for c, a in controls:
        data.ctrl[:] = c
        data.act[:] = a
        mujoco.mj_step(phys.model.ptr, data, env.n_sub_steps)
    phys.measure()
    return np.asarray(phys.state)


def _timed_call(fn: Callable[[], Any]) -> tuple[float, float]:
    """Wall and CPU time (all threads of this process) of ``fn()``, after a collection."""
    gc.collect()
    c0 = time.process_time()
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start, time.process_time() - c0


def _recorder_time(env: Any, scenario: Any, result: Any, path: Path) -> float:
    """Wall time of recording a finished run (open, series, close), as ``runner.run`` does."""
    from experiments.recording import Recorder

    def record() -> None:
        rec = Recorder(path)
        rec.begin(env, scenario)
        try:
            rec.log_run(result.trajectory, result.summary())
        finally:
            rec.close(result.trajectory)

    wall = _timed_call(record)[0]
    path.unlink()
    return wall


def ideal_runs_per_second(vehicle: str, seconds: float = 1.0) -> dict:
    """Ideal-model (``envs.kinematic``) runs per second of the vehicle's default controller
    from the parallel-parking start (at least 3 runs; controller construction not timed)."""
    import controllers
    from experiments import runner, scenarios

    scenario = scenarios.parking(vehicle, "parallel", backend="kinematic")
    env, _ = runner.build(scenario)
    runs, wall, result = 0, 0.0, None
    while runs < 3 or wall < seconds:
        ctl = controllers.make(env, scenario.controller, **dict(scenario.params))
        start = time.perf_counter()
        result = runner.run(env, ctl, scenario)
        wall += time.perf_counter() - start
        runs += 1
    return {"vehicle": vehicle, "controller": scenario.controller, "case": scenario.case,
            "status": result.status, "runs": runs, "runs_per_s": runs / wall,
            "samples": len(result.trajectory)}


def _max_rss_mb() -> float:
    """Peak resident set size of this process so far [MB]: ``VmHWM`` of
    ``/proc/self/status`` on Linux (``getrusage``'s ``ru_maxrss`` keeps the peak of the
    process that forked a spawned worker, before its ``exec``), else ``getrusage``."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    # ru_maxrss is in kilobytes on Linux (bytes on macOS).
    scale = 1.0 / 1024 if sys.platform != "darwin" else 1.0 / 1024**2
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def _rss_mb() -> float | None:
    """Current resident set size [MB] (Linux ``/proc/self/statm``; ``None`` elsewhere)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") / 1024**2


def peak_memory(vehicle: str, seconds: float = 60.0) -> dict:
    """Memory of a ``seconds`` long physics run with recording (:class:`Slalom` driving, so
    the run lasts the whole time). Meant for a fresh process (see :func:`run_bench`). Two
    identical runs: the first for the resident set size (current RSS before the run and after
    it with its result alive, and the process's peak RSS, which includes the imports), the
    second under ``tracemalloc`` for the peak of the Python heap during the run (numpy arrays
    included; MuJoCo's and Rerun's native buffers are not)."""
    import envs
    from experiments import runner, scenarios
    from experiments.recording import Recorder

    env = envs.make(vehicle, "mujoco")
    scenario = dataclasses.replace(
        scenarios.custom(vehicle, [0.0] * env.system.n, backend="mujoco", t_final=seconds,
                         case="memory", note="Slalom open-loop driving"),
        controller="slalom", params={}, tol=-1.0)
    out: dict[str, Any] = {"vehicle": vehicle, "sim_time": seconds}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "memory.rrd"
        gc.collect()
        rss_before = _rss_mb()
        result = runner.run(env, Slalom(vehicle, env.system.m), scenario, recorder=Recorder(path))
        rss_after = _rss_mb()
        out.update(status=result.status, samples=len(result.trajectory),
                   rss_before_run_mb=rss_before, rss_after_run_mb=rss_after,
                   rss_increase_mb=(rss_after - rss_before) if rss_before is not None else None,
                   peak_rss_mb=_max_rss_mb(), rrd_mb=path.stat().st_size / 1e6)
        del result
        gc.collect()
        tracemalloc.start()
        runner.run(env, Slalom(vehicle, env.system.m), scenario,
                   recorder=Recorder(Path(tmp) / "memory2.rrd"))
        out["python_peak_mb"] = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    return out
