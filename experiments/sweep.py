"""Many perturbed runs of one (system, controller, scenario, perturbation family): a sweep.

``sweep(config, out)`` runs ``config.n`` runs. Run ``i`` draws its perturbation from
``SeedSequence(config.seed, spawn_key=(i,))`` (:func:`experiments.perturbations.run_seed`),
builds the scenario's environment with the perturbed model, wraps the controller in the
perturbed loop, and runs it with ``experiments.runner.run``. Its row (inputs, the exact
perturbation, status, reason, metrics) is appended to ``OUT/results.csv`` and flushed as soon as
the run finishes, so:

* a killed sweep loses no finished run; ``resume=True`` runs only the missing indices and never
  writes an index twice (a row cut short by the kill is dropped and redone);
* the same seed gives the same rows whatever the number of workers, the backend (local
  processes or Ray) and the order in which runs finish — :func:`read_table` sorts by index.
  Wall-clock times, which no seed fixes, go to ``OUT/timing.csv`` instead.

A run that raises, or exceeds ``run_timeout`` seconds of wall time, or whose worker process
dies, becomes a row with status ``error``, ``wall_timeout`` or ``crashed`` and a reason; the
sweep goes on. ``OUT/sweep.json`` holds the configuration (a resume must match it; ``n`` may
grow). ``record`` (``failures|all|none``) writes ``OUT/runs/run_<index>.rrd`` per run.

Backends: ``local`` (default) — ``concurrent.futures.ProcessPoolExecutor`` with ``workers``
processes (see ``experiments.sweep_executors`` for the start method; a worker ignores Ctrl-C, which the
parent handles, and exits when the parent dies); ``ray`` — one Ray task per run on the cluster at ``address`` (``None``:
a local Ray instance with ``workers`` CPUs), at most ``workers`` runs in flight.
"""


from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

from experiments.sweep_executors import LocalPool, Progress, local_runs, ray_runs
from experiments.sweep_lock import SweepLock
from experiments.sweep_run import (
    BACKENDS,
    CRASHED,
    ERROR,
    RECORD_CHOICES,
    WALL_TIMEOUT,
    SweepConfig,
    run_one,
)
from experiments.sweep_table import (
    COLUMNS,
    MANIFEST,
    QUARANTINE,
    RESULTS,
    TIMING,
    TIMING_COLUMNS,
    SweepError,
    complete_lines,
    format_line,
    quarantine,
    read_table,
    split_lines,
    upgrade_legacy,
)

__all__ = [
    "SweepConfig",
    "SweepError",
    "SweepSummary",
    "COLUMNS",
    "RECORD_CHOICES",
    "BACKENDS",
    "RESULTS",
    "MANIFEST",
    "TIMING",
    "ERROR",
    "WALL_TIMEOUT",
    "CRASHED",
    "sweep",
    "run_one",
    "read_table",
    "read_manifest",
    "add_sweep_parser",
]


def read_manifest(out: str | os.PathLike) -> SweepConfig:
    """The configuration of the sweep in directory ``out``."""
    path = Path(out) / MANIFEST
    if not path.exists():
        raise SweepError(f"{out} holds no sweep ({MANIFEST} is missing)")
    try:
        data = json.loads(path.read_text())
    except (ValueError, OSError) as exc:  # JSONDecodeError, UnicodeDecodeError, unreadable
        raise SweepError(f"{path} is damaged (not JSON: {exc}); start the sweep in a new "
                         f"--out") from None
    if not isinstance(data, dict) or not isinstance(data.get("config"), dict):
        raise SweepError(f"{path} is damaged (no 'config' table); start the sweep in a new "
                         f"--out")
    try:
        return SweepConfig.from_dict(data["config"])
    except TypeError as exc:  # a required setting missing
        raise SweepError(f"{path} is damaged ({exc}); start the sweep in a new --out") from None


# -- the sweep ------------------------------------------------------------------------------


@dataclass
class SweepSummary:
    """What a call to :func:`sweep` did.

    Attributes:
        out: the sweep directory; table: path of ``results.csv``.
        n: runs in the sweep; done_before: rows already there (resume); ran: rows added.
        counts: statuses over all rows; wall_time: seconds of this call.
        quarantined: lines a resume moved to ``QUARANTINE`` (damaged or foreign).
    """

    out: Path
    table: Path
    n: int
    done_before: int
    ran: int
    counts: dict[str, int]
    wall_time: float
    quarantined: int = 0


_IDENTITY = ("system", "controller", "case", "env", "family", "strength", "seed")


def _prepare(cfg: SweepConfig, out: Path, resume: bool) -> tuple[set[int], SweepConfig, int]:
    """Create or reopen the sweep directory (its lock held); the indices already done and the
    number of lines moved to ``QUARANTINE``: damaged ones, rows of another sweep or beyond
    ``n``, and timing lines of no kept row or of an index timed before."""
    table = out / RESULTS
    manifest = out / MANIFEST
    if manifest.exists() or table.exists():
        if not resume:
            raise SweepError(f"{out} already holds a sweep; give --resume to complete it or "
                             f"another --out")
        old = read_manifest(out)
        diff = [k for k in old.to_dict()
                if k not in SweepConfig.RESUMABLE and old.to_dict()[k] != cfg.to_dict()[k]]
        if diff:
            raise SweepError(
                f"cannot resume {out}: it was started with different settings: "
                + ", ".join(f"{k} = {old.to_dict()[k]!r} (now {cfg.to_dict()[k]!r})"
                            for k in diff))
        if cfg.n < old.n:
            raise SweepError(f"cannot resume {out} with n = {cfg.n}: it already has n = {old.n}")
    _write_atomic(manifest, json.dumps({"config": cfg.to_dict(), "columns": list(COLUMNS)},
                                       indent=2) + "\n")
    upgrade_legacy(table)
    lines = complete_lines(table)
    moved = 0
    if not lines:
        table.write_text(",".join(COLUMNS) + "\n")
        done: set[int] = set()
    else:
        rows, bad = split_lines(lines, COLUMNS, table, identity=_identity(cfg), n=cfg.n)
        if bad:
            quarantine(table, bad, _without(lines, bad))
            moved += len(bad)
        done = {r["index"] for r in rows}
    moved += _prepare_timing(out / TIMING, done)
    return done, cfg, moved


def _identity(cfg: SweepConfig) -> dict:
    """The cells every row of this sweep has, as its rows write them (``strength`` is empty
    when a magnitude is given; a table of an earlier version has no magnitude cell)."""
    d = cfg.to_dict()
    ident = {k: d[k] for k in _IDENTITY}
    if cfg.magnitude is not None:
        ident["strength"] = None
        ident["magnitude"] = cfg.magnitude
    return ident


def _without(lines: list[str], bad: list[tuple[int, str, str]]) -> list[str]:
    skipped = {number for number, _, _ in bad}
    return [line for n, line in enumerate(lines, start=1) if n not in skipped]


def _prepare_timing(timing: Path, done: set[int]) -> int:
    """Keep one timing line per finished row; the others go to ``QUARANTINE``."""
    header = ",".join(TIMING_COLUMNS)
    lines = complete_lines(timing)
    if not lines:
        timing.write_text(header + "\n")
        return 0
    first = 2 if lines[0] == header else 1  # a foreign first line is checked as a row
    bad: list[tuple[int, str, str]] = []
    keep = [header]
    seen: set[int] = set()
    for number, line in enumerate(lines[first - 1:], start=first):
        cells = line.split(",")
        try:
            index = int(cells[0]) if len(cells) == len(TIMING_COLUMNS) else None
        except ValueError:
            index = None
        if index is None:
            bad.append((number, line, "damaged timing line"))
        elif index not in done:
            bad.append((number, line, f"timing of run {index}, which has no kept row"))
        elif index in seen:
            bad.append((number, line, f"run {index} timed before"))
        else:
            seen.add(index)
            keep.append(line)
    if bad or first == 1:
        quarantine(timing, bad, keep)
    return len(bad)


def _write_atomic(path: Path, text: str) -> None:
    """``path`` replaced whole (a kill or a full disk leaves the old or the new file)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def sweep(config: SweepConfig, out: str | os.PathLike, workers: int = 1,
          backend: str = "local", address: str | None = None, resume: bool = False,
          progress: bool = True, bar: Progress | None = None,
          pool: LocalPool | None = None) -> SweepSummary:
    """Run the sweep ``config`` into directory ``out`` (see the module docstring).

    Rows are written as runs finish (append + flush per row). ``KeyboardInterrupt``
    (Ctrl-C, or SIGTERM through the CLI) stops the sweep after flushing what finished; the
    rows on disk are then a subset that ``resume=True`` completes. ``bar``: a progress bar
    shared with a caller that runs several sweeps (``experiments.atlas``); it is advanced
    by this sweep's rows, the ones already done included, and left open. ``pool``: local
    worker processes shared with the caller's other sweeps (``backend="local"``; its worker
    count replaces ``workers``), left running.
    """
    start = time.perf_counter()
    config.validate()
    if backend not in BACKENDS:
        raise SweepError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if not (isinstance(workers, int) and workers >= 1):
        raise SweepError(f"workers must be a positive integer, got {workers!r}")
    if address is not None and backend != "ray":
        raise SweepError("--address is for the ray backend (give --backend ray)")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise SweepError(f"cannot write the sweep directory {str(out)!r}: "
                         f"{exc.strerror or exc}") from None
    with SweepLock(out):
        return _sweep_locked(config, out, workers, backend, address, resume, progress, start,
                             bar, pool)


def _sweep_locked(config: SweepConfig, out: Path, workers: int, backend: str,
                  address: str | None, resume: bool, progress: bool,
                  start: float, bar: Progress | None,
                  pool: LocalPool | None = None) -> SweepSummary:
    done, cfg, moved = _prepare(config, out, resume)
    todo = [i for i in range(cfg.n) if i not in done]
    own_bar = bar is None
    if bar is None:
        bar = Progress(cfg.n, len(done), enabled=progress)
    else:
        bar.done += len(done)
    written = set(done)
    ran = 0
    with open(out / RESULTS, "a", newline="") as table, open(out / TIMING, "a") as timing:
        def emit(row: dict) -> None:
            nonlocal ran
            i = row["index"]
            wall = row.pop("_wall_time", None)
            cpu = row.pop("_cpu_time", None)
            if i in written or row["status"] == "interrupted":
                return  # never twice; an interrupted run is not finished
            table.write(format_line(row, COLUMNS))
            table.flush()
            written.add(i)
            ran += 1
            timing.write(f"{i},{'' if wall is None else repr(wall)},"
                         f"{'' if cpu is None else repr(cpu)},{backend},{workers}\n")
            timing.flush()
            bar.update(row["status"])

        try:
            if todo:
                if backend == "local":
                    local_runs(cfg, todo, out, workers, emit, pool)
                else:
                    ray_runs(cfg, todo, out, workers, address, emit)
        finally:
            if own_bar:
                bar.close()
    rows = read_table(out)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return SweepSummary(out, out / RESULTS, cfg.n, len(done), ran, counts,
                        time.perf_counter() - start, quarantined=moved)


# -- CLI ------------------------------------------------------------------------------------


def _parse_param(items: Sequence[str] | None) -> dict[str, Any]:
    """``--param K=V`` as for ``nhpark run`` (``experiments.arguments.parse_params``), with a list of
    numbers kept as the JSON list that ``sweep.json`` stores, so that a resumed sweep compares
    equal."""
    from experiments.arguments import parse_params

    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in parse_params(items, "--param").items()}


def _sigterm(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Within the block, SIGTERM stops the work as Ctrl-C does (``KeyboardInterrupt``: what
    finished is flushed); the previous handler is restored after it."""
    previous = signal.signal(signal.SIGTERM, _sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``nhpark sweep``: exit 0 when every run has a row, 2 on bad input, 130 when
    interrupted (rows so far kept; ``--resume`` completes them)."""
    from experiments import perturbations

    try:
        if args.magnitude is not None and args.strength is not None:
            raise SweepError("give --strength or --magnitude, not both (moderate is "
                             "magnitude 0.5, max magnitude 1)")
        config = SweepConfig(
            system=args.system, controller=args.controller, case=args.case,
            family=args.perturb, strength=args.strength or "moderate",
            magnitude=args.magnitude, n=args.n, seed=args.seed,
            env=args.env, t_final=args.t_final, tol=args.tol,
            params=_parse_param(args.param), record=args.record,
            run_timeout=args.run_timeout)
        with sigterm_interrupts():
            summary = sweep(config, args.out, workers=args.workers, backend=args.backend,
                            address=args.address, resume=args.resume,
                            progress=not args.quiet)
    except (SweepError, perturbations.PerturbationError) as exc:
        print(f"nhpark: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"nhpark: sweep interrupted; finished runs are in {Path(args.out) / RESULTS}; "
              f"run the same command with --resume to complete it", file=sys.stderr)
        return 130
    if summary.quarantined:
        print(f"nhpark: moved {summary.quarantined} damaged or foreign line(s) to "
              f"{Path(args.out) / QUARANTINE}; their runs were redone", file=sys.stderr)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary.counts.items()))
    print(f"{summary.table}: {summary.done_before + summary.ran}/{summary.n} runs "
          f"({summary.ran} new, {summary.wall_time:.1f} s): {counts}")
    return 0


def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nhpark sweep`` on an ``argparse`` subparsers object (``func`` default:
    :func:`cmd_sweep`, which returns the exit status)."""
    from experiments import perturbations

    p = subparsers.add_parser(
        "sweep", help="many perturbed runs into a resumable results table",
        description="Run N perturbed runs of one (system, controller, case, perturbation "
                    "family); rows go to OUT/results.csv as runs finish; --resume completes "
                    "a killed sweep. See docs/robustness.md.")
    p.add_argument("--system", required=True, help="catalogue name (see `nhpark systems`)")
    p.add_argument("--controller", required=True, help="controller name (`nhpark controllers`)")
    p.add_argument("--case", help="thesis or parking case (default: the system's first)")
    p.add_argument("--perturb", required=True, metavar="FAMILY",
                   help="perturbation family: " + ", ".join(perturbations.FAMILIES))
    p.add_argument("--strength", default=None, choices=perturbations.STRENGTHS,
                   help="moderate (default) or max: the magnitudes 0.5 and 1")
    p.add_argument("--magnitude", type=float, default=None, metavar="M",
                   help="perturbation magnitude M >= 0 (0 nominal, 0.5 moderate, 1 max, "
                        "larger up to the family's physical limit; docs/robustness/atlas.md)")
    p.add_argument("--n", type=int, required=True, help="number of runs")
    p.add_argument("--seed", type=int, required=True, help="sweep seed")
    p.add_argument("--workers", type=int, default=1, help="parallel runs (default 1)")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep directory")
    p.add_argument("--resume", action="store_true", help="complete the sweep in DIR")
    p.add_argument("--record", default="none", choices=RECORD_CHOICES,
                   help="write DIR/runs/run_<i>.rrd for failures, all runs or none (default)")
    p.add_argument("--backend", default="local", choices=BACKENDS,
                   help="local processes (default) or a Ray cluster")
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--env", default="mujoco", choices=("mujoco", "kinematic"),
                   help="physics (default) or the ideal model")
    p.add_argument("--t-final", type=float, dest="t_final",
                   help="horizon [s] (default: the vehicle's default_horizon, else 30)")
    p.add_argument("--tol", type=float,
                   help="convergence tolerance on ||x|| (default: on MuJoCo the largest ball "
                        "inside the parking box, so that converged means parked; 1e-6 on the "
                        "ideal model)")
    p.add_argument("--param", action="append", metavar="K=V", help="controller parameter")
    p.add_argument("--run-timeout", type=float, default=120.0, dest="run_timeout",
                   help="wall-clock budget per run [s] (default 120)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.sweep ...`` (the same arguments as ``nhpark sweep``)."""
    parser = argparse.ArgumentParser(prog="nhpark")
    sub = parser.add_subparsers(dest="command")
    add_sweep_parser(sub)
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
