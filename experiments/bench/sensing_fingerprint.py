"""Fingerprints of the estimated state, to check that an optimisation of ``envs.sensing``
keeps every estimate bit for bit.

``python -m experiments.bench.sensing_fingerprint record OUT.json`` runs a fixed set of short
closed loops and estimator drives and writes, per run, the sha256 of the float64 bytes of what
the estimator produced; ``compare A.json B.json`` names every run whose fingerprint differs
(exit 1) or says that all are the same.

The runs (:func:`runs`): every vehicle with its speed controller (``speed.SPEED_CONTROLLERS``,
parallel start, no convergence stop) under ``odometry`` and ``fused`` sensing on two seeds;
fused runs with outlier fixes rejected by the gate, with a fix latency longer than the fix
period, with a push that slides the vehicle, and a second run of an environment; the
``nhpark run --json`` summary of a recorded fused run (its wall time and recording path left
out) and the recorded estimate, its ellipses and its path; and estimators driven directly
through the guards that closed loops rarely reach: a lost estimate that relocks on the fixes
and a wheel spinning off the ground (as ``tests/envs/test_sensing.py`` makes them).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

__all__ = ["runs", "fingerprints", "main"]

HORIZON = 6.0
"""Simulated seconds of each closed loop [s]."""


def _digest(*arrays: Any) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()


def _closed_loop(vehicle: str, mode: str, seed: int, runs: int = 1, **options: Any) -> dict:
    import controllers
    import envs
    from experiments import scenarios
    from envs.sensing import SensorModel
    from experiments.bench.speed import SPEED_CONTROLLERS

    sensors = {k: options.pop(k) for k in list(options)
               if k in {f.name for f in dataclasses.fields(SensorModel)}}
    env = envs.make(vehicle, "mujoco", sensing=mode, sensing_seed=seed,
                    sensors=sensors or None, **options)
    x0 = scenarios.parking_cases(vehicle)["parallel"]
    for _ in range(runs):  # the last run is fingerprinted (runs > 1: an env used again)
        tr = env.rollout(controllers.make(env, SPEED_CONTROLLERS[vehicle]), x0, HORIZON,
                         tol=-1.0)
    est = env.estimator
    s = tr.meta["sensing"]
    return {"estimate": _digest(tr.channels["estimate"], tr.channels["estimate_covariance"]),
            "trajectory": _digest(tr.t, tr.x, tr.u),
            "filter": _digest(est.nis, est.s, est.P),
            "counts": [s["fixes_used"], s["fixes_rejected"], est.relocks, len(tr)],
            "status": tr.status}


def _summary(vehicle: str, seed: int) -> dict:
    from experiments import runner, scenarios

    scenario = scenarios.resolve(vehicle, "parallel", backend="mujoco", t_final=HORIZON,
                                 backend_options={"sensing": "fused", "sensing_seed": seed})
    with tempfile.TemporaryDirectory() as tmp:
        result = runner.execute(scenario, record=Path(tmp) / "run.rrd")
        recorded = _recorded_estimate(Path(tmp) / "run.rrd")
    out = result.summary()
    out.pop("wall_time")
    out.pop("recording")
    text = json.dumps(out, sort_keys=True)
    return {"summary": hashlib.sha256(text.encode()).hexdigest(), "recording": recorded}


def _recorded_estimate(path: Path) -> str:
    """The sha256 of every column but the row ids of the recording's estimate entities (the
    estimate, its ellipses, its path)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    h = hashlib.sha256()
    for chunk in RrdReader(str(path)).stream():
        if "/estimate" not in chunk.entity_path:
            continue
        rb = chunk.to_record_batch()
        h.update(chunk.entity_path.encode())
        for name in sorted(rb.schema.names):
            if not name.startswith("rerun.controls"):
                h.update(name.encode())
                column = rb.column(name)
                if pa.types.is_duration(column.type):
                    column = column.cast(pa.int64())
                h.update(repr(column.to_pylist()).encode())
    return h.hexdigest()


def still_estimator(mode: str, **sensors: Any):
    """A fwd_car estimator of ``mode`` without gyro noise or bias (unless ``sensors`` set
    them), started at the origin, and the ``qpos`` list it reads."""
    import envs
    from envs.sensing import make_estimator

    env = envs.make("fwd_car", "mujoco")
    est = make_estimator(mode, env.vehicle, env.physics.model.ptr, 0.01,
                         {"gyro_arw": 0.0, "gyro_bias": 0.0, **sensors}, seed=3)
    q = [0.0] * env.physics.model.nq
    est.reset(q, 0.0, 0.0, 0.0)
    return est, q


def _driven(kind: str) -> dict:
    """An estimator driven without physics, every tick's estimate and covariance kept."""
    if kind == "relock":
        est, q = still_estimator("fused", relock_after=5)
        a = b = None
    else:
        est, q = still_estimator("odometry" if kind == "spin" else "fused", gyro_arw=1e-3,
                        gyro_bias=1e-3, fix_period=0.05, fix_latency=0.12)
        a, b = est.wheel_qadr
    out = []
    for k in range(300):
        if kind == "relock":
            est.update(q, 0.5, 0.0, 0.0)
        else:  # one wheel spinning, the other rolling an arc
            q[a] += 0.15
            q[b] += 0.01 * (k % 7)
            est.update(q, 0.001 * k, 0.0002 * k, 0.001 * k)
        out.append(np.concatenate([est.s, est.P.ravel()]))
    return {"estimate": _digest(out, est.nis),
            "counts": [est.fixes_used, est.fixes_rejected, est.relocks]}


def runs() -> Iterator[tuple[str, Callable[[], dict]]]:
    """The named runs whose fingerprints are compared (module docstring)."""
    for vehicle in ("unicycle", "fwd_car", "trailer_robot", "fire_truck"):
        for mode in ("odometry", "fused"):
            for seed in (0, 5):
                yield f"{vehicle}/{mode}/seed{seed}", (
                    lambda v=vehicle, m=mode, s=seed: _closed_loop(v, m, s))
    yield "unicycle/fused/outliers", lambda: _closed_loop(
        "unicycle", "fused", 2, outlier_probability=0.3)
    yield "fire_truck/fused/outliers", lambda: _closed_loop(
        "fire_truck", "fused", 3, outlier_probability=0.3)
    yield "fwd_car/fused/latency-over-period", lambda: _closed_loop(
        "fwd_car", "fused", 4, fix_period=0.05, fix_latency=0.12)
    yield "trailer_robot/fused/latency-over-period", lambda: _closed_loop(
        "trailer_robot", "fused", 6, fix_period=0.1, fix_latency=0.3, outlier_probability=0.1)
    yield "unicycle/fused/push", lambda: _closed_loop(
        "unicycle", "fused", 1, push_force=400.0, push_direction=90.0, push_time=1.0,
        push_duration=0.5)
    yield "fwd_car/fused/seed0/second-run", lambda: _closed_loop("fwd_car", "fused", 0, runs=2)
    yield "fwd_car/summary", lambda: _summary("fwd_car", 8)
    yield "driven/relock", lambda: _driven("relock")
    yield "driven/spin", lambda: _driven("spin")
    yield "driven/latency", lambda: _driven("latency")


def fingerprints(only: str | None = None) -> dict[str, dict]:
    """The fingerprint of every run of :func:`runs` (``only``: the runs whose name contains it)."""
    return {name: run() for name, run in runs() if only is None or only in name}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.bench.sensing_fingerprint",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="write the fingerprints to OUT (JSON)")
    rec.add_argument("out", type=Path)
    rec.add_argument("--only", help="only the runs whose name contains this")
    cmp_ = sub.add_parser("compare", help="compare two recorded fingerprint files")
    cmp_.add_argument("a", type=Path)
    cmp_.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    if args.command == "record":
        result = fingerprints(args.only)
        args.out.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
        for name, fp in result.items():
            print(name, fp.get("counts", ""), fp.get("status", ""))
        return 0
    for p in (args.a, args.b):
        if not p.is_file():
            parser.error(f"no fingerprint file {p}; make one with: record {p}")
    a, b = (json.loads(p.read_text()) for p in (args.a, args.b))
    differ = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
    missing = sorted(a.keys() ^ b.keys())
    for k in differ:
        print(f"differs: {k}")
    for k in missing:
        print(f"in one file only: {k}")
    if not differ:
        print(f"{len(a.keys() & b.keys())} runs identical bit for bit")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
