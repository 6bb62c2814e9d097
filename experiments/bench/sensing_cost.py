"""What the sensing model costs the recorded closed loop (``nhpark bench``, "Sensing").

:func:`sensing_cost` times, per control tick, the recorded run (``runner.run`` with a
``Recorder``) of a vehicle's speed controller (``SPEED_CONTROLLERS``, parallel start, no
convergence stop) with each estimating sensing mode (``envs.sensing``: ``odometry``,
``fused``) against the same run with ``ideal`` sensing, in interleaved repetitions: the
estimator's prediction, fixes and re-prediction of the latency, the encoders' quantisation,
and the recording of the estimate and its covariance ellipse.

Two ratios per mode, each the median over the repetitions of the mode's time per tick over
the ideal run's in the same repetition:

* ``own controller``: the controller sees the estimate and follows its own path, so the
  ratio includes whatever the estimate changes in the controller's work;
* ``replayed inputs``: the ideal run's inputs are replayed (``speed.Replay``) in every mode,
  so the physics steps match and the ratio is the sensing model's own cost over the
  testbed without a controller.

``python -m experiments.bench.sensing_cost [--quick] [--vehicles a,b] [--repeats N]`` prints
the table alone, with the horizon and repetitions of ``nhpark bench`` (``--quick``: of
``nhpark bench --quick``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from experiments.bench.speed import SPEED_CONTROLLERS, Replay, _timed_call

__all__ = ["SENSING_MODES", "sensing_cost", "format_sensing"]

SENSING_MODES = ("odometry", "fused")
"""The estimating modes timed against ``ideal``."""


def sensing_cost(vehicle: str, horizon: float = 30.0, repeats: int = 5,
                 tmp_dir: str | Path | None = None) -> dict:
    """Per-tick cost of the recorded closed loop of ``vehicle`` with each of
    :data:`SENSING_MODES` over ``ideal`` (module docstring); sensor noise seed 0."""
    import controllers
    import envs
    from experiments import runner, scenarios
    from experiments.recording import Recorder

    scenario = dataclasses.replace(
        scenarios.parking(vehicle, "parallel", controller=SPEED_CONTROLLERS[vehicle],
                          backend="mujoco", t_final=horizon), tol=-1.0)
    modes = ("ideal", *SENSING_MODES)
    env = {m: envs.make(vehicle, "mujoco", sensing=m) for m in modes}
    reference = runner.run(env["ideal"], controllers.make(env["ideal"], scenario.controller,
                                                          **dict(scenario.params)), scenario)
    replay = Replay(reference.trajectory)
    tmp = tempfile.TemporaryDirectory(dir=tmp_dir)
    count = iter(range(10**9))

    def per_tick(mode: str, replayed: bool) -> float:
        e = env[mode]
        if replayed:
            replay.reset(np.asarray(scenario.x0))
            ctl: Any = replay
        else:
            ctl = controllers.make(e, scenario.controller, **dict(scenario.params))
        path = Path(tmp.name) / f"{mode}-{next(count)}.rrd"
        out: list[Any] = []
        wall, _ = _timed_call(lambda: out.append(
            runner.run(e, ctl, scenario, recorder=Recorder(path))))
        path.unlink()
        return wall / max(out[0].trajectory.n_commands, 1)

    us: dict[str, dict[str, list[float]]] = {k: {m: [] for m in modes}
                                             for k in ("own", "replayed")}
    try:
        for _ in range(repeats):
            for kind in us:
                for m in modes:
                    us[kind][m].append(1e6 * per_tick(m, kind == "replayed"))
    finally:
        tmp.cleanup()
    rows = {}
    for kind, times in us.items():
        rows[kind] = {
            "ideal_us_per_tick": statistics.median(times["ideal"]),
            **{f"{m}_us_per_tick": statistics.median(times[m]) for m in SENSING_MODES},
            **{f"{m}_over_ideal": statistics.median(
                [a / b for a, b in zip(times[m], times["ideal"])]) for m in SENSING_MODES},
        }
    return {"vehicle": vehicle, "controller": scenario.controller, "repeats": repeats,
            "control_ticks": reference.trajectory.n_commands, **rows}


def format_sensing(results: dict) -> str:
    """The sensing costs of ``results["sensing_cost"]`` as a Markdown table."""
    lines = ["| vehicle | controller | inputs | ideal µs/tick | odometry µs/tick | "
             "fused µs/tick | **odometry / ideal** | **fused / ideal** |",
             "|---|---|---|---|---|---|---|---|"]
    for v, r in results.get("sensing_cost", {}).items():
        for kind, label in (("own", "own controller"), ("replayed", "replayed")):
            c = r[kind]
            lines.append(f"| {v} | {r['controller']} | {label} | {c['ideal_us_per_tick']:.1f} | "
                         f"{c['odometry_us_per_tick']:.1f} | {c['fused_us_per_tick']:.1f} | "
                         f"**{c['odometry_over_ideal']:.2f}** | **{c['fused_over_ideal']:.2f}** |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """The Sensing table of ``nhpark bench`` alone (module docstring)."""
    from experiments.bench.config import VEHICLES, BenchConfig

    parser = argparse.ArgumentParser(prog="python -m experiments.bench.sensing_cost",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="the horizon and repetitions of nhpark bench --quick")
    parser.add_argument("--vehicles", default=",".join(VEHICLES),
                        help=f"comma-separated (default: {','.join(VEHICLES)})")
    parser.add_argument("--repeats", type=int, default=None,
                        help="interleaved repetitions (default: the bench's)")
    args = parser.parse_args(argv)
    vehicles = [v.strip() for v in args.vehicles.split(",") if v.strip()]
    unknown = [v for v in vehicles if v not in VEHICLES]
    if unknown or not vehicles:
        parser.error(f"unknown vehicle(s) {', '.join(unknown) or '(none given)'}; valid: "
                     f"{', '.join(VEHICLES)}")
    config = BenchConfig.quick() if args.quick else BenchConfig()
    repeats = config.speed_repeats if args.repeats is None else args.repeats
    if repeats < 1:
        parser.error(f"--repeats must be at least 1, got {repeats}")
    results = {"sensing_cost": {v: sensing_cost(v, config.speed_horizon, repeats)
                                for v in vehicles}}
    print(format_sensing(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
