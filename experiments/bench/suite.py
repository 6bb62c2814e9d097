"""``nhpark bench``: speed against bare MuJoCo and the thesis' controllers next to the baselines.

One run of the benchmark suite (docs/benchmarks.md) measures, in one process and side by side:

* **speed** per MuJoCo vehicle: bare ``mujoco.mj_step`` on the vehicle's model, the closed loop
  (``env.rollout``: the dm_control physics and task, the controller, one sample per control
  tick), the closed loop with a Rerun recording (``runner.run`` with a ``Recorder``: rollout,
  metrics, ``.rrd`` file), all over the *same physics steps*, and their ratios; the same loop
  with the controller replaced by a replay of its inputs (what the testbed costs without the
  controller's own arithmetic);
* the **cost of the sensing model** per vehicle: the recorded closed loop per control tick
  with ``odometry`` and ``fused`` sensing over ``ideal``, with the controller's own path and
  with the ideal run's inputs replayed (``experiments/bench/sensing_cost.py``);
* the **cost of a controller call** of each vehicle's thesis controllers on MuJoCo (parallel
  start, median wall and CPU time per call, ``experiments/bench/controller_cost.py``);
* the **dm_control environment's overhead** per vehicle: ``environment.step`` (action mapping,
  physics, measurement, observation) against bare ``mj_step`` of the same physics steps, on a
  validation pattern, timed segment by segment back to back (``experiments/bench/env_overhead.py``);
* **ideal-model runs per second** (``envs.kinematic``, the default controller, parallel parking);
* **memory** of a 60 s physics run with recording, each in a fresh process: resident set size
  before and after the run and the process's peak (``/proc/self/status``), and the peak of the
  Python heap during the run (``tracemalloc``);
* the **comparison table**: for each vehicle, its thesis cases and parallel-parking cases, every
  registered controller (thesis and baselines, ``controllers.pairs()``), on the ideal model and
  on MuJoCo: status, final error, time to tolerance, path length, path-length ratio to the lower
  bound (Reeds-Shepp shortest path for the car's minimum turning radius, Euclidean distance for
  the unicycle, which turns in place) and cusps.

Timings are wall times (``time.perf_counter``; CPU times are reported too). Bare stepping
replays the closed loop's own actuator controls, so it steps exactly the same physics (checked:
it ends in the same state, bit for bit). On a shared machine the speed of a core drifts by up
to 2x between seconds, so every timed run sits between two bare blocks and its ratio is taken
to their mean; the reported ratio is the median over ``repeats`` repetitions, the speeds are
the fastest. ``docs/benchmarks.md`` holds the committed results and says how to regenerate
them::

    nhpark bench [--json] [--quick] [--out DIR]
"""


from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from experiments.bench import env_overhead
from experiments.bench.comparison import (
    comparison_worker,
    comparison_tasks,
    format_comparison,
    format_summary,
    format_value,
    summarize,
)
from experiments.bench.config import VEHICLES, BenchConfig
from experiments.bench.controller_cost import COST_PAIRS, call_costs
from experiments.bench.sensing_cost import format_sensing, sensing_cost
from experiments.bench.speed import ideal_runs_per_second, peak_memory, speed_figures

__all__ = ["run_bench", "format_speed", "format_markdown", "cmd_bench", "add_bench_parser",
           "main"]


# -- the whole suite -------------------------------------------------------------------------


def _machine() -> dict:
    import mujoco

    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = None
    return {"cpu_count": os.cpu_count(), "load_average": load,
            "python": platform.python_version(), "mujoco": mujoco.__version__,
            "platform": platform.platform()}


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def run_bench(config: BenchConfig | None = None, quiet: bool = False,
              command: str = "nhpark bench") -> dict:
    """Run the suite (see the module docstring) and return one JSON-ready dict.

    Order: the speed figures first, alone in this process (nothing else of ours runs then);
    then the comparison table in ``config.workers`` fresh processes; then the memory runs, each
    in a fresh process (its peak RSS is its own).
    """
    config = config or BenchConfig()
    config.check()
    started = time.perf_counter()
    out: dict[str, Any] = {"command": command, "config": dataclasses.asdict(config),
                           "machine_before": _machine(),
                           "settings": {"timestep": 0.002, "control_timestep": 0.01}}
    speed = {}
    for v in config.vehicles:
        _log(f"speed: {v} ...", quiet)
        speed[v] = speed_figures(v, config.speed_horizon, config.speed_repeats)
    out["speed"] = speed
    out["sensing_cost"] = {}
    for v in config.vehicles:
        _log(f"sensing cost: {v} ...", quiet)
        out["sensing_cost"][v] = sensing_cost(v, config.speed_horizon, config.speed_repeats)
    _log("controller cost ...", quiet)
    out["controller_cost"] = call_costs(
        [pair for pair in COST_PAIRS if pair[0] in config.vehicles], config.speed_horizon)
    out["env_overhead"] = {}
    for v in config.vehicles:
        _log(f"env overhead: {v} ...", quiet)
        out["env_overhead"][v] = env_overhead.bench_vehicle(v, config.env_overhead_seconds)
    out["ideal_runs_per_s"] = {}
    for v in config.vehicles:
        out["ideal_runs_per_s"][v] = ideal_runs_per_second(v, config.ideal_seconds)

    tasks = comparison_tasks(config)
    _log(f"comparison: {len(tasks)} runs on {config.workers} process(es) ...", quiet)
    ctx = multiprocessing.get_context("spawn")
    args = [(t, config.t_final, config.wall_limit) for t in tasks]
    t0 = time.perf_counter()
    with ctx.Pool(config.workers) as pool:
        rows = []
        for k, row in enumerate(pool.imap(comparison_worker, args, chunksize=1)):
            rows.append(row)
            _log(f"  [{k + 1}/{len(tasks)}] {row['system']} {row['case']} {row['controller']} "
                 f"{row['env']}: {row['status']} ({row['wall_time']:.1f} s)", quiet)
    out["comparison"] = rows
    out["comparison_wall_time_s"] = time.perf_counter() - t0

    _log("memory ...", quiet)
    with ctx.Pool(min(config.workers, len(config.memory_vehicles)) or 1,
                  maxtasksperchild=1) as pool:
        mem = pool.starmap(peak_memory, [(v, config.memory_seconds)
                                         for v in config.memory_vehicles], chunksize=1)
    out["memory"] = {m["vehicle"]: m for m in mem}
    out["machine_after"] = _machine()
    out["wall_time_s"] = time.perf_counter() - started
    return out


# -- output ----------------------------------------------------------------------------------


def format_speed(results: dict) -> str:
    """The speed figures as Markdown tables."""
    lines = [
        "| vehicle | controller | ticks | bare mj_step steps/s | closed loop steps/s | "
        "recorded steps/s | **recorded / bare** | rollout / bare | testbed / bare |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for v, s in results.get("speed", {}).items():
        lines.append(
            f"| {v} | {s['controller']} | {s['control_ticks']} | {s['bare_steps_per_s']:,.0f} | "
            f"{s['closed_loop_steps_per_s']:,.0f} | {s['recorded_steps_per_s']:,.0f} | "
            f"**{s['closed_loop_over_bare']:.2f}** | {s['rollout_over_bare']:.2f} | "
            f"{s['testbed_over_bare']:.2f} |")
    lines += ["", "| vehicle | bare mj_step µs/tick | controller µs/tick | metrics µs/tick | "
                  "recorder µs/tick | .rrd MB | bare replays the run |",
              "|---|---|---|---|---|---|---|"]
    for v, s in results.get("speed", {}).items():
        lines.append(f"| {v} | {s['bare_us_per_tick']:.1f} | {s['controller_us_per_tick']:.1f} | "
                     f"{s['metrics_us_per_tick']:.1f} | {s['recorder_us_per_tick']:.1f} | "
                     f"{s['rrd_bytes'] / 1e6:.2f} | {'yes' if s['bare_replays_run'] else 'NO'} |")
    speeds = [(v, s) for v, s in results.get("speed", {}).items() if "per_tick_us" in s]
    if speeds:
        lines += ["", "| vehicle | per tick [µs]: physics | env loop | controller | recorder | "
                      "metrics | other | floor / bare (free controller) |",
                  "|---|---|---|---|---|---|---|---|"]
        for v, s in speeds:
            b = s["per_tick_us"]
            lines.append(f"| {v} | {b['physics']:.1f} | {b['env_loop']:.1f} | "
                         f"{b['controller']:.1f} | {b['recorder']:.1f} | {b['metrics']:.1f} | "
                         f"{b['other']:.1f} | {s['floor_over_bare']:.2f} |")
    costs = results.get("controller_cost", [])
    if costs:
        lines += ["", "| vehicle | thesis controller | calls | median µs/call | p90 µs/call | "
                      "median CPU µs/call |",
                  "|---|---|---|---|---|---|"]
        for r in costs:
            lines.append(f"| {r['system']} | {r['controller']} | {r['calls']} | "
                         f"{r['median_us']:.1f} | {r['p90_us']:.1f} | {r['cpu_median_us']:.1f} |")
    overhead = results.get("env_overhead", {})
    if overhead:
        lines += ["", "| vehicle | dm_control env, pattern | bare mj_step steps/s | "
                      "env control steps/s | bare µs/tick | env µs/tick | **env / bare** | "
                      "paired | same physics |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for v, r in overhead.items():
            lines.append(
                f"| {v} | {r['pattern']} | {r['bare_steps_per_s']:,.0f} | "
                f"{r['env_control_steps_per_s']:,.0f} | {r['bare_us_per_tick']:.1f} | "
                f"{r['env_us_per_tick']:.1f} | **{r['overhead_ratio']:.2f}** | "
                f"{r['paired_ratio']:.2f} | {'yes' if r['same_physics'] else 'NO'} |")
    ideal = results.get("ideal_runs_per_s", {})
    if ideal:
        lines += ["", "| vehicle | ideal-model controller | runs/s | samples per run |",
                  "|---|---|---|---|"]
        for v, r in ideal.items():
            lines.append(f"| {v} | {r['controller']} | {r['runs_per_s']:.2f} | {r['samples']} |")
    mem = results.get("memory", {})
    if mem:
        lines += ["", "| vehicle | recorded run, samples | RSS before MB | RSS after MB | "
                      "process peak RSS MB | Python heap peak MB | .rrd MB |",
                  "|---|---|---|---|---|---|---|"]
        for v, r in mem.items():
            lines.append(f"| {v} | {r['sim_time']:g} s, {r['samples']} ({r['status']}) | "
                         f"{format_value(r['rss_before_run_mb'], '.0f')} | "
                         f"{format_value(r['rss_after_run_mb'], '.0f')} | {r['peak_rss_mb']:.0f} | "
                         f"{r['python_peak_mb']:.1f} | {r['rrd_mb']:.2f} |")
    return "\n".join(lines)


def format_markdown(results: dict) -> str:
    """The whole result as Markdown (speed, summary per controller, comparison rows)."""
    m = results.get("machine_before", {})
    parts = [
        f"Command: `{results.get('command', 'nhpark bench')}`; total wall time "
        f"{results.get('wall_time_s', 0.0):.0f} s; {m.get('cpu_count')} CPUs, load average "
        f"{m.get('load_average')} before and {results.get('machine_after', {}).get('load_average')}"
        f" after; Python {m.get('python')}, MuJoCo {m.get('mujoco')}.",
        "",
        "### Speed (timestep 2 ms, control 10 ms; speeds: fastest repeat; ratios: median over "
        "repeats of the time over the neighbouring bare blocks)",
        "",
        format_speed(results),
    ]
    if results.get("sensing_cost"):
        parts += ["", "### Sensing (recorded closed loop per control tick over ideal sensing; "
                  "median over repeats of the ratio in each repeat)", "",
                  format_sensing(results)]
    rows = results.get("comparison", [])
    if rows:
        parts += ["", "### Comparison summary (per controller, over its cases)", "",
                  format_summary(summarize(rows)), "", "### Comparison runs", "",
                  format_comparison(rows)]
    return "\n".join(parts) + "\n"


def _print_text(results: dict) -> None:
    print(format_markdown(results))


# -- command line ----------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    """``nhpark bench``: run, print (Markdown, or one JSON object with ``--json``), save."""
    changes: dict[str, Any] = {}
    if args.vehicles:
        vehicles = tuple(v.strip() for v in args.vehicles.split(",") if v.strip())
        changes["vehicles"] = vehicles
        changes["memory_vehicles"] = tuple(v for v in (("fwd_car",) if args.quick else VEHICLES)
                                           if v in vehicles) or vehicles[:1]
    if args.workers is not None:
        changes["workers"] = args.workers
    try:
        config = BenchConfig.quick(**changes) if args.quick else BenchConfig(**changes)
        config.check()
    except (TypeError, ValueError) as exc:
        print(f"nhpark: error: {exc}", file=sys.stderr)
        return 2
    command = "nhpark bench" + (" --quick" if args.quick else "") + (" --json" if args.json else "")
    results = run_bench(config, quiet=args.json and not args.verbose, command=command)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "bench.json").write_text(json.dumps(results, indent=1, default=_json_default))
    (out_dir / "bench.md").write_text(format_markdown(results))
    if args.json:
        print(json.dumps(results, default=_json_default))
    else:
        _print_text(results)
        print(f"saved {out_dir / 'bench.json'} and {out_dir / 'bench.md'}", file=sys.stderr)
    return 0


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def add_bench_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``bench`` on an ``argparse`` subparsers object (``set_defaults(func=...)``)."""
    p = subparsers.add_parser(
        "bench", help="speed against bare mj_step, and the thesis' controllers next to the "
                      "baselines",
        description="Speed figures (bare mj_step, closed loop, with recording, ratios; "
                    "ideal-model runs/s; peak memory of a 60 s recorded run) and the comparison "
                    "table of every controller on every vehicle's cases, ideal model and MuJoCo.")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quick", action="store_true",
                   help="parallel parking only, shorter timings (about a minute)")
    p.add_argument("--out", default="bench-results",
                   help="directory for bench.json and bench.md (default: ./bench-results)")
    p.add_argument("--vehicles", help=f"comma-separated subset of {', '.join(VEHICLES)}")
    p.add_argument("--workers", type=int, help="processes for the comparison table (default 2)")
    p.add_argument("--verbose", action="store_true", help="progress on stderr also with --json")
    p.set_defaults(func=cmd_bench)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.bench`` (the same as ``nhpark bench``)."""
    parser = argparse.ArgumentParser(prog="python -m experiments.bench")
    sub = parser.add_subparsers(dest="command")
    add_bench_parser(sub)
    args = parser.parse_args(["bench", *(argv if argv is not None else sys.argv[1:])])
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
