"""Fingerprints of a fixed set of physics runs, to show that a change of the loop's code left
every result the same bit for bit.

The set: each MuJoCo vehicle with the thesis controller of its speed figure
(``experiments.bench.speed.SPEED_CONTROLLERS``) from the parallel-parking start, nominal and
with the ``all`` perturbation family at magnitude 0.5 (one draw of a tuning seed), each with
and without a Rerun recording; and a unicycle run thinned to a budget of 64 samples (phase
changes, the held-back last sample), with and without recording. Each run is fingerprinted
by sha256 digests of its summary (without wall time and the recording's path), of every array
of its trajectory (float64 bytes: times, states, inputs, diagnostics, channels), of its phases
and meta, and, for a recorded run, of every series in the ``.rrd`` (rows sorted by step, so
that where the streaming flushes fell does not matter; static entities as last logged).

    python -m experiments.bench.fingerprint OUT.json [--t-final 8]
    python -m experiments.bench.fingerprint --compare BEFORE.json AFTER.json
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["SEED", "fingerprints", "differences", "main"]

SEED = 1234
"""The sweep seed of the perturbed runs' draw (run 0): a tuning seed."""
THINNED_BUDGET = 64


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _array_digest(a: Any) -> str:
    a = np.ascontiguousarray(np.asarray(a, dtype=float))
    return _digest(str(a.shape).encode() + a.tobytes())


def _json_digest(value: Any) -> str:
    return _digest(json.dumps(value, sort_keys=True, default=str).encode())


def trajectory_fingerprint(traj: Any) -> dict[str, Any]:
    """Digests of every array of a trajectory, its phases and meta, and its end."""
    out: dict[str, Any] = {"t": _array_digest(traj.t), "x": _array_digest(traj.x),
                           "u": _array_digest(traj.u),
                           "phase": _digest("\n".join(map(str, traj.phase)).encode()),
                           "n_samples": len(traj), "n_commands": traj.n_commands,
                           "status": traj.status, "reason": traj.reason,
                           "meta": _json_digest(traj.meta)}
    for name in sorted(traj.diagnostics):
        out[f"diagnostic:{name}"] = _array_digest(traj.diagnostics[name])
    for name in sorted(traj.channels):
        out[f"channel:{name}"] = _array_digest(traj.channels[name])
    return out


def recording_fingerprint(path: str | Path) -> dict[str, str]:
    """Digests of the series of a ``.rrd`` file: per temporal entity and set of columns, its
    rows sorted by step; per static entity, its last value (``/summary`` without its
    wall-time line). Row ids (random) are left out."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    temporal: dict[tuple[str, tuple[str, ...]], list[tuple]] = {}
    static: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        cols = {}
        for i in range(batch.num_columns):
            name, col = batch.schema.field(i).name, batch.column(i)
            if "rowid" in name.replace("_", "").lower():
                continue
            cols[name] = col.cast(pa.int64()) if pa.types.is_duration(col.type) else col
        if chunk.is_static:
            static[chunk.entity_path] = {k: v.to_pylist() for k, v in cols.items()}
        else:
            key = (chunk.entity_path, tuple(cols))
            temporal.setdefault(key, []).extend(zip(*[v.to_pylist() for v in cols.values()]))
    out = {}
    for (entity, names), rows in temporal.items():
        step = names.index("step")
        rows.sort(key=lambda r: r[step])
        out[f"series {entity} [{','.join(names)}]"] = _digest(repr(rows).encode())
    for entity, value in static.items():
        if entity == "/summary":
            value = {k: ["\n".join(line for line in str(v).splitlines()
                                   if "wall_time" not in line) for v in vals]
                     for k, vals in value.items()}
        out[f"static {entity}"] = _digest(repr(sorted(value.items())).encode())
    return out


def _run_fingerprint(result: Any, recorder: Any) -> dict[str, Any]:
    summary = result.summary()
    for key in ("wall_time", "recording"):
        summary.pop(key, None)
    out = {"summary": _json_digest(summary), **trajectory_fingerprint(result.trajectory)}
    if recorder is not None:
        out["rrd"] = recording_fingerprint(recorder.path)
    return out


def _vehicle_run(vehicle: str, family: str, record: bool, t_final: float,
                 tmp: Path) -> dict[str, Any]:
    import controllers
    import envs
    from experiments import perturbations, runner, scenarios
    from experiments.bench.speed import SPEED_CONTROLLERS
    from experiments.recording import Recorder

    base = scenarios.parking(vehicle, "parallel", controller=SPEED_CONTROLLERS[vehicle],
                             backend="mujoco", t_final=t_final)
    pert = perturbations.sample(family, 0.5, base, perturbations.run_seed(SEED, 0))
    scenario = pert.start(base)
    env = envs.make(scenario.system, scenario.backend,
                    **{**dict(scenario.backend_options), **pert.env_options()})
    pert.apply_to_env(env)
    controller = pert.wrap(controllers.make(env, scenario.controller, **dict(scenario.params)),
                           env.system, env.control_timestep)
    recorder = Recorder(tmp / f"{vehicle}-{family}.rrd") if record else None
    return _run_fingerprint(runner.run(env, controller, scenario, recorder=recorder), recorder)


class _Phases:
    """Constant inputs in three phases (0-3 s, 3-7 s, after), a diagnostic at every call."""

    def reset(self, x0: np.ndarray, t0: float = 0.0) -> None:
        pass

    def __call__(self, t: float, x: np.ndarray) -> Any:
        from envs.control import Command

        phase = "a" if t < 3.0 else ("b" if t < 7.0 else "c")
        return Command(np.array([0.2, 0.3]), phase=phase, diagnostics={"V": float(x @ x)})


def _thinned_run(record: bool, tmp: Path) -> dict[str, Any]:
    import envs
    from envs import vehicle_env
    from experiments import runner, scenarios
    from experiments.recording import Recorder

    defaults = vehicle_env._Samples.__init__.__defaults__
    vehicle_env._Samples.__init__.__defaults__ = (THINNED_BUDGET,)
    try:
        env = envs.make("unicycle", "mujoco")
        scenario = dataclasses.replace(
            scenarios.custom("unicycle", (0.0, 0.0, 0.0), backend="mujoco", t_final=10.0),
            tol=-1.0)
        recorder = Recorder(tmp / f"thinned-{record}.rrd") if record else None
        return _run_fingerprint(runner.run(env, _Phases(), scenario, recorder=recorder),
                                recorder)
    finally:
        vehicle_env._Samples.__init__.__defaults__ = defaults


def fingerprints(t_final: float = 8.0, quiet: bool = False) -> dict[str, dict]:
    """The fingerprints of the whole set (see the module), by run name."""
    from envs.vehicles import VEHICLES

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for vehicle in VEHICLES:
            for family in ("none", "all"):
                for record in (False, True):
                    name = f"{vehicle}/{family}/{'recorded' if record else 'plain'}"
                    out[name] = _vehicle_run(vehicle, family, record, t_final, Path(tmp))
                    if not quiet:
                        print(f"{name}: {out[name]['status']}, {out[name]['n_samples']} "
                              f"samples", file=sys.stderr)
        for record in (False, True):
            out[f"thinned/{'recorded' if record else 'plain'}"] = _thinned_run(record, Path(tmp))
    return out


def differences(before: Any, after: Any, path: str = "") -> list[str]:
    """Every entry that differs between two fingerprint sets, as ``path: before != after``."""
    if isinstance(before, dict) and isinstance(after, dict):
        return [d for k in sorted(set(before) | set(after))
                for d in differences(before.get(k), after.get(k), f"{path}/{k}")]
    return [] if before == after else [f"{path}: {before!r} != {after!r}"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.bench.fingerprint",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="JSON file to write the fingerprints to")
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"),
                        help="compare two fingerprint files instead")
    parser.add_argument("--t-final", type=float, default=8.0, dest="t_final",
                        help="horizon of the vehicle runs [s] (default 8)")
    args = parser.parse_args(argv)
    if args.compare:
        try:
            before, after = (json.loads(Path(p).read_text()) for p in args.compare)
        except (OSError, ValueError) as exc:
            print(f"cannot read the fingerprint files: {exc}", file=sys.stderr)
            return 2
        diffs = differences(before, after)
        for line in diffs[:50]:
            print(line)
        print("identical" if not diffs else f"{len(diffs)} differences")
        return 1 if diffs else 0
    if args.out is None:
        parser.error("give OUT.json to write, or --compare BEFORE AFTER")
    if not (args.t_final > 0):
        parser.error(f"--t-final must be a positive number of seconds, got {args.t_final}")
    Path(args.out).write_text(json.dumps(fingerprints(args.t_final), indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
