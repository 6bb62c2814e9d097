"""Recording overhead: the same physics run with and without a Rerun recording.

Runs the front-wheel-drive car on MuJoCo for ``t_final`` seconds at the default 10 ms control
rate, ``repeats`` times each way, alternating, and prints the fastest wall time of
``runner.run`` both ways and their ratio (target: at most 1.2). The fastest of several repeats
is the least disturbed by other processes on a shared machine (the median ratio is printed
too). The recorded time includes opening the file, the static geometry, the columnar series
and finalising the file.

The recorder's cost in main-thread CPU time (``time.thread_time``, which other processes on
the machine do not inflate as they do wall time) is printed per tick two ways: the median
CPU time of the recorded runs minus that of the plain runs (everything the recorder adds to
the run's own thread, per-sample calls included), and the CPU time inside its calls
(``begin``, the flushes, ``log_run``, ``close``), per tick.

By default the car plays a fixed parking-like manoeuvre (forward, steer, back, steer, with a
phase change at every segment), so that every repeat simulates the whole ``t_final`` whatever
the state of the feedback controllers; ``--controller NAME`` times a registered controller
instead (from the parallel-parking start).

    python -m experiments.bench.recording_overhead [--t-final 30] [--repeats 7] [--controller NAME] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from envs.control import Command
from experiments import runner, scenarios
from experiments.recording import Recorder

TARGET_RATIO = 1.2
PATTERN = "manoeuvre"


class Manoeuvre:
    """Open-loop fwd_car inputs (steering rate, rear-axle speed), a segment per second:
    forward, steer left, back, steer right, repeated; each segment is a phase."""

    _SEGMENTS = (("forward", (0.0, 0.5)), ("steer-left", (0.4, 0.0)), ("back", (0.0, -0.5)),
                 ("steer-right", (-0.4, 0.0)))

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        pass

    def __call__(self, t: float, x: np.ndarray) -> Command:
        k = int(t + 1e-9)
        phase, u = self._SEGMENTS[k % len(self._SEGMENTS)]
        return Command(np.array(u), phase=phase, diagnostics={"V": 0.5 * float(x @ x)},
                       until=float(k + 1))


class _CpuRecorder(Recorder):
    """A :class:`Recorder` that adds up the main-thread CPU time of its calls other than the
    per-sample count (``begin``, the flushes, ``log_run``, ``close``)."""

    cpu_seconds = 0.0

    def begin(self, *args, **kwargs):
        return self._timed(super().begin, *args, **kwargs)

    def _stream_new(self, *args, **kwargs):
        return self._timed(super()._stream_new, *args, **kwargs)

    def log_run(self, *args, **kwargs):
        return self._timed(super().log_run, *args, **kwargs)

    def close(self, *args, **kwargs):
        return self._timed(super().close, *args, **kwargs)

    def _timed(self, call, *args, **kwargs):
        start = time.thread_time()
        try:
            return call(*args, **kwargs)
        finally:
            self.cpu_seconds += time.thread_time() - start


def _build(scenario: scenarios.Scenario, controller: str):
    if controller == PATTERN:
        import envs

        return envs.make(scenario.system, "mujoco"), Manoeuvre()
    return runner.build(scenario)


def measure(t_final: float = 30.0, repeats: int = 7, controller: str = PATTERN) -> dict:
    """Fastest wall times [s] of a physics run without and with recording, and their ratio."""
    named = None if controller == PATTERN else controller
    scenario = scenarios.resolve("fwd_car", "parallel", controller=named, backend="mujoco",
                                 t_final=t_final)
    if controller == PATTERN:
        from dataclasses import replace

        scenario = replace(scenario, controller=PATTERN, params={}, tol=1e-9)
    controller_name = controller
    plain, recorded, samples = [], [], 0
    plain_cpu, recorded_cpu, calls_cpu = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            env, controller = _build(scenario, controller_name)
            start, cpu = time.perf_counter(), time.thread_time()
            result = runner.run(env, controller, scenario)
            plain.append(time.perf_counter() - start)
            plain_cpu.append(time.thread_time() - cpu)
            samples = len(result.trajectory)

            env, controller = _build(scenario, controller_name)
            path = Path(tmp) / f"run{k}.rrd"
            recorder = _CpuRecorder(path)
            start, cpu = time.perf_counter(), time.thread_time()
            runner.run(env, controller, scenario, recorder=recorder)
            recorded.append(time.perf_counter() - start)
            recorded_cpu.append(time.thread_time() - cpu)
            calls_cpu.append(recorder.cpu_seconds)
            size = path.stat().st_size
    base, rec = min(plain), min(recorded)
    per_tick = 1e6 / max(samples, 1)
    return {
        "system": scenario.system,
        "controller": scenario.controller,
        "t_final": t_final,
        "samples": samples,
        "repeats": repeats,
        "without_recording_s": base,
        "with_recording_s": rec,
        "ratio": rec / base,
        "median_ratio": statistics.median(recorded) / statistics.median(plain),
        "recording_overhead_us_per_step": 1e6 * (rec - base) / max(samples, 1),
        "recorder_cpu_us_per_tick": per_tick * (statistics.median(recorded_cpu)
                                                - statistics.median(plain_cpu)),
        "recorder_calls_cpu_us_per_tick": [round(per_tick * c, 2) for c in calls_cpu],
        "recorder_calls_cpu_median_us_per_tick": per_tick * statistics.median(calls_cpu),
        "rrd_bytes": size,
        "target_ratio": TARGET_RATIO,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.bench.recording_overhead",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default=PATTERN,
                        help=f"a registered fwd_car controller, or {PATTERN!r} (default)")
    parser.add_argument("--t-final", type=float, default=30.0, dest="t_final")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = measure(args.t_final, args.repeats, args.controller)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['system']} / {out['controller']} on mujoco, {out['samples']} control ticks, "
              f"fastest of {out['repeats']}:")
        print(f"  without recording  {out['without_recording_s']:.3f} s")
        print(f"  with recording     {out['with_recording_s']:.3f} s "
              f"({out['rrd_bytes'] / 1e6:.2f} MB .rrd)")
        print(f"  ratio              {out['ratio']:.3f}  (target <= {TARGET_RATIO}); "
              f"{out['recording_overhead_us_per_step']:.1f} us per step; "
              f"median ratio {out['median_ratio']:.3f}")
        print(f"  recorder CPU       {out['recorder_cpu_us_per_tick']:.1f} us per tick "
              f"(main thread, recorded minus plain, medians); inside its calls "
              f"{out['recorder_calls_cpu_median_us_per_tick']:.1f} us per tick (median; "
              f"{min(out['recorder_calls_cpu_us_per_tick']):.1f}-"
              f"{max(out['recorder_calls_cpu_us_per_tick']):.1f})")
    return 0 if out["ratio"] <= TARGET_RATIO else 1


if __name__ == "__main__":
    sys.exit(main())
