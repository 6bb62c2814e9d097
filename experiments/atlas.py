"""The robustness leaderboard of one vehicle: every controller × perturbation family × magnitude.

``atlas(config, out)`` runs, for each controller registered for the system and each
perturbation family, one sweep (``experiments.sweep``) per magnitude of the grid, into
``OUT/cells/<controller>/<family>/m<magnitude>/``. Every cell has the same seed, case and
horizon, so run ``i`` of a (family, magnitude) draws the same perturbation for every controller
(``experiments.perturbations.run_seed``): controllers are compared on identical worlds. Each
cell is a resumable sweep, so ``resume=True`` completes a killed atlas, local processes or Ray.
Magnitude 0 is the nominal world of every family, so it is one cell per controller,
``OUT/cells/<controller>/none/m0/`` (family ``none``), the first point of every curve
(:func:`cell_family`); ``atlas.csv`` holds its runs once.

Success is the pose criterion (``experiments.sweep_run.spec_errors``): at the end of the run
every position within the system's parking tolerance (2 cm) of the set point and every angle,
modulo 2π, within 1°; the rollout stops once the state has stayed in the largest ball inside
that box (:func:`parking_ball`) for the convergence hold.

From the cells (:class:`AtlasCell`) it computes, per (controller, family) (:class:`Score`):

* ``margin`` — the largest grid magnitude up to which every cell's success rate is at least
  :data:`MARGIN_RATE` (``None`` when the smallest magnitude already fails);
* ``score`` — the mean success rate over the grid (a cell not run because of the early stop
  counts as 0).

Early stop: the magnitudes of a (controller, family) curve run in increasing order, and after
:data:`STOP_AFTER` consecutive magnitudes with success rate below :data:`STOP_RATE` the larger
ones are not run (marked ``stopped``); their success rate is taken as 0.

Writes ``OUT/atlas.json`` (the configuration), ``OUT/atlas.csv`` (one row per run: the sweep
columns and ``success``), ``OUT/leaderboard.md`` and ``OUT/plots/``: per family, success rate
against magnitude with Wilson 95 % bands, one curve per controller; and a controller × family
heat map of margins. ``docs/robustness/atlas.md`` documents the magnitude axis.

This module runs the cells and writes the files; the configuration is
``experiments.atlas_config``, the cells' statistics, the scores, the leaderboard and the plots
``experiments.atlas_report``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, Mapping

# The configuration (atlas_config) and the scores and leaderboard (atlas_report), re-exported:
# an atlas' users import them from here.
from experiments.atlas_config import MANIFEST as ATLAS_MANIFEST
from experiments.atlas_config import (
    DEFAULT_MAGNITUDES,
    AtlasConfig,
    AtlasError,
    criterion_text,
    parking_ball,
)
from experiments.atlas_report import (
    MARGIN_RATE,
    STOP_AFTER,
    STOP_RATE,
    AtlasCell,
    AtlasResult,
    Score,
    cell_summary,
    leaderboard,
    margin,
    scores,
    stop_index,
    success,
    write_plots,
)
from experiments.sweep import sigterm_interrupts, sweep
from experiments.sweep_executors import LocalPool, Progress
from experiments.sweep_run import BACKENDS, RECORD_CHOICES
from experiments.sweep_table import (
    COLUMNS,
    RESULTS,
    SweepError,
    format_line,
    parse_lines,
    read_table,
)

__all__ = ["AtlasConfig", "AtlasCell", "Score", "AtlasResult", "AtlasError",
           "DEFAULT_MAGNITUDES", "MARGIN_RATE", "STOP_RATE", "STOP_AFTER", "ATLAS_COLUMNS",
           "NOMINAL", "parking_ball", "cell_family", "cell_dir", "atlas", "collect",
           "read_atlas", "success", "cell_summary", "scores", "stop_index", "margin",
           "add_atlas_parser", "criterion_text"]

MANIFEST = ATLAS_MANIFEST
TABLE = "atlas.csv"
LEADERBOARD = "leaderboard.md"
ATLAS_COLUMNS = (*COLUMNS, "success")
"""``atlas.csv``: a sweep row and ``success`` (the pose criterion, see the module docstring)."""


NOMINAL = "none"
"""The family of the magnitude-0 cells: the nominal world."""


def cell_family(family: str, magnitude: float) -> str:
    """The family whose sweep is the cell ``(family, magnitude)`` of a curve: at magnitude 0
    every family's ranges collapse to the nominal model (``perturbations.ranges_at``), so the
    cell is the nominal world, :data:`NOMINAL`, run once per controller and shared by the
    curves of every family."""
    return NOMINAL if magnitude == 0 else family


def cell_dir(out: Path, controller: str, family: str, magnitude: float) -> Path:
    """The sweep directory of the cell ``(controller, family, magnitude)`` of a curve."""
    return out / "cells" / controller / cell_family(family, magnitude) / f"m{magnitude:g}"


def _prepare(cfg: AtlasConfig, out: Path, resume: bool) -> None:
    manifest = out / MANIFEST
    if manifest.exists():
        if not resume:
            raise AtlasError(f"{out} already holds an atlas; give --resume to complete it "
                             f"or another --out")
        old = AtlasConfig.from_dict(json.loads(manifest.read_text())["config"]).to_dict()
        new = cfg.to_dict()
        diff = [k for k in old if k not in AtlasConfig.RESUMABLE and old[k] != new[k]]
        if diff:
            raise AtlasError(f"cannot resume {out}: it was started with different settings: "
                             + ", ".join(f"{k} = {old[k]!r} (now {new[k]!r})" for k in diff))
    elif out.exists() and any(out.iterdir()) and not resume:
        raise AtlasError(f"{out} is not empty and holds no atlas; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    manifest.write_text(json.dumps({"config": cfg.to_dict()}, indent=2) + "\n")


def atlas(config: AtlasConfig, out: str | os.PathLike, workers: int = 1,
          backend: str = "local", address: str | None = None, resume: bool = False,
          progress: bool = True, plots: bool = True) -> AtlasResult:
    """Run the atlas ``config`` into ``out`` (see the module docstring) and write its table,
    leaderboard and plots. ``KeyboardInterrupt`` keeps every finished run (``resume=True``
    completes them)."""
    start = time.perf_counter()
    cfg = config.resolved()
    if backend not in BACKENDS:
        raise AtlasError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if not (isinstance(workers, int) and workers >= 1):
        raise AtlasError(f"workers must be a positive integer, got {workers!r}")
    if address is not None and backend != "ray":
        raise AtlasError("--address is for the ray backend (give --backend ray)")
    if cfg.record not in RECORD_CHOICES:
        raise AtlasError(f"unknown record choice {cfg.record!r}; valid: "
                         f"{', '.join(RECORD_CHOICES)}")
    for c in cfg.controllers:  # every name and number, before anything runs
        for f in cfg.families:
            try:
                cfg.cell(c, f, cfg.magnitudes[-1]).validate()
            except SweepError as exc:
                raise AtlasError(f"{c} / {f}: {exc}") from None
    out = Path(out)
    _prepare(cfg, out, resume)
    curves = [(c, f) for c in cfg.controllers for f in cfg.families]
    bar = Progress(len(curves) * len(cfg.magnitudes) * cfg.n, enabled=progress, label="atlas")
    ran = 0
    rows: dict[tuple[str, str, float], list[dict] | None] = {}
    # Ray installs its own SIGTERM handler; the caller's comes back once Ray is shut down
    previous_term = signal.getsignal(signal.SIGTERM)
    ray_started = backend == "ray" and _start_ray(address, workers)
    # one set of local workers for every cell: a pool per cell would start and warm up
    # its workers hundreds of times
    pool = LocalPool(workers) if backend == "local" else None
    try:
        for c, f in curves:
            rates: list[float] = []
            for k, m in enumerate(cfg.magnitudes):
                if stop_index(rates) is not None:
                    rows[(c, f, m)] = None
                    bar.total -= cfg.n
                    continue
                d = cell_dir(out, c, f, m)
                summary = sweep(cfg.cell(c, cell_family(f, m), m), d, workers=workers,
                                backend=backend,
                                address=address, resume=d.exists(), bar=bar, pool=pool)
                ran += summary.ran
                cell_rows = read_table(d)
                rows[(c, f, m)] = cell_rows
                rates.append(sum(success(r) for r in cell_rows) / len(cell_rows))
    except BaseException:
        if pool is not None:
            pool.kill()
            pool = None
        raise
    finally:
        if pool is not None:
            pool.close()
        bar.close()
        if ray_started:
            import ray

            ray.shutdown()
            signal.signal(signal.SIGTERM, previous_term)
    cells = [cell_summary(c, f, m, rows[(c, f, m)]) for c, f in curves for m in cfg.magnitudes]
    result = AtlasResult(out, cfg, cells, scores(cells), ran, 0.0)
    _write_table(out / TABLE, cfg, rows)
    if plots:
        result.plots = write_plots(result, out / "plots")
    (out / LEADERBOARD).write_text(leaderboard(result))
    result.wall_time = time.perf_counter() - start
    return result


def _start_ray(address: str | None, workers: int) -> bool:
    """Start Ray once for all the cells (each sweep would otherwise start and stop its own);
    whether this call started it."""
    try:
        import ray
    except ImportError as exc:
        raise AtlasError("the ray backend needs Ray: pip install 'nhpark[ray]' "
                         f"(or 'ray>=2.40'); {exc}") from None
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
    if address is None:
        kwargs["num_cpus"] = workers
    ray.init(address=address, **kwargs)
    return True


def _write_table(path: Path, cfg: AtlasConfig,
                 rows: Mapping[tuple[str, str, float], list[dict] | None]) -> None:
    """``atlas.csv``: every run once (the nominal cell of a controller is shared by its
    curves)."""
    written: set[tuple[str, str, float]] = set()
    with open(path, "w", newline="") as fh:
        fh.write(",".join(ATLAS_COLUMNS) + "\n")
        for c in cfg.controllers:
            for f in cfg.families:
                for m in cfg.magnitudes:
                    key = (c, cell_family(f, m), m)
                    if key in written:
                        continue
                    written.add(key)
                    for r in rows[(c, f, m)] or ():
                        fh.write(format_line({**r, "success": "true" if success(r) else
                                              "false"}, ATLAS_COLUMNS))


def collect(out: str | os.PathLike) -> AtlasResult:
    """The atlas in ``out`` as it stands on disk, finished or not: a cell whose sweep holds all
    its ``n`` rows is summarised, the early stop is applied to each curve as :func:`atlas`
    applies it, and every other cell is ``pending``. ``ran`` and ``wall_time`` are 0 (nothing
    was run)."""
    out = Path(out)
    manifest = out / MANIFEST
    try:
        cfg = AtlasConfig.from_dict(json.loads(manifest.read_text())["config"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AtlasError(f"no readable atlas at {out} ({type(exc).__name__}: {exc})") from None
    cells = []
    for c in cfg.controllers:
        for f in cfg.families:
            rates: list[float] = []
            for m in cfg.magnitudes:
                d = cell_dir(out, c, f, m)
                if stop_index(rates) is not None:
                    cells.append(cell_summary(c, f, m, None))
                    continue
                rows = read_table(d) if (d / RESULTS).exists() else []
                if len(rows) < cfg.n:
                    cells.append(cell_summary(c, f, m, None, pending=True))
                    rates.append(math.nan)  # unknown: the early stop cannot count it
                    continue
                cells.append(cell_summary(c, f, m, rows))
                rates.append(sum(success(r) for r in rows) / len(rows))
    return AtlasResult(out, cfg, cells, scores(cells), 0, 0.0)


def read_atlas(out: str | os.PathLike) -> list[dict]:
    """The rows of ``OUT/atlas.csv`` (the sweep columns decoded, ``success`` a bool)."""
    path = Path(out) / TABLE
    if not path.exists():
        raise AtlasError(f"no atlas table at {path}")
    rows = parse_lines(path.read_text().splitlines(), ATLAS_COLUMNS, path, unique_index=False)
    for r in rows:
        r["success"] = r["success"] == "true"
    return rows


# -- CLI ------------------------------------------------------------------------------------


def _names(text: str | None) -> tuple[str, ...]:
    if text is None:
        return ()
    items = tuple(s.strip() for s in text.split(","))
    if not any(items):
        raise AtlasError("an empty list was given; give comma-separated names")
    return tuple(s for s in items if s)


def _magnitudes(text: str | None) -> tuple[float, ...]:
    if text is None:
        return DEFAULT_MAGNITUDES
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise AtlasError("the magnitude grid is empty; give magnitudes >= 0, e.g. "
                         + ",".join(f"{m:g}" for m in DEFAULT_MAGNITUDES))
    out = []
    for s in items:
        try:
            out.append(float(s))
        except ValueError:
            raise AtlasError(f"--magnitudes {s!r}: not a number; give magnitudes >= 0 (0 "
                             f"nominal, 0.5 moderate, 1 max)") from None
    return tuple(out)


def cmd_atlas(args: argparse.Namespace) -> int:
    """``nhpark atlas``: exit 0 when every cell is done, 2 on bad input, 130 when
    interrupted (finished runs kept; ``--resume`` completes them)."""
    from experiments import perturbations

    try:
        config = AtlasConfig(
            system=args.system, n=args.n, seed=args.seed,
            controllers=_names(args.controllers), families=_names(args.families),
            magnitudes=_magnitudes(args.magnitudes), case=args.case, env=args.env,
            t_final=args.t_final, tol=args.tol, record=args.record,
            run_timeout=args.run_timeout)
        with sigterm_interrupts():
            result = atlas(config, args.out, workers=args.workers, backend=args.backend,
                           address=args.address, resume=args.resume,
                           progress=not args.quiet)
    except (SweepError, perturbations.PerturbationError) as exc:
        print(f"nhpark: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"nhpark: atlas interrupted; finished runs are in {args.out}/cells; run the "
              f"same command with --resume to complete it", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    else:
        print(f"{result.out / LEADERBOARD}: {len(result.cells)} cells, {result.ran} runs "
              f"new, {result.wall_time:.1f} s")
    return 0


def add_atlas_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nhpark atlas`` (``func``: :func:`cmd_atlas`)."""
    from experiments import perturbations

    p = subparsers.add_parser(
        "atlas", help="the robustness leaderboard of one vehicle",
        description="Every controller x perturbation family x magnitude of one vehicle, as "
                    "resumable sweeps; writes OUT/atlas.csv, OUT/leaderboard.md and plots. "
                    "See docs/robustness/atlas.md.")
    p.add_argument("--system", required=True, help="vehicle (catalogue name)")
    p.add_argument("--controllers", help="comma-separated (default: every one registered)")
    p.add_argument("--families", help="comma-separated perturbation families (default: "
                   "every one that applies, and all): " + ", ".join(perturbations.FAMILIES))
    p.add_argument("--magnitudes", help="comma-separated, increasing (default "
                   + ",".join(f"{m:g}" for m in DEFAULT_MAGNITUDES) + ")")
    p.add_argument("--n", type=int, required=True, help="runs per cell")
    p.add_argument("--seed", type=int, required=True, help="seed of every cell")
    p.add_argument("--out", required=True, metavar="DIR", help="atlas directory")
    p.add_argument("--workers", type=int, default=1, help="parallel runs (default 1)")
    p.add_argument("--backend", default="local", choices=BACKENDS)
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--resume", action="store_true", help="complete the atlas in DIR")
    p.add_argument("--record", default="none", choices=RECORD_CHOICES,
                   help="write a recording per failing run, every run or none (default)")
    p.add_argument("--json", action="store_true", help="print cells and scores as JSON")
    p.add_argument("--case", default="parallel", help="start (default parallel)")
    p.add_argument("--env", default="mujoco", choices=("mujoco", "kinematic"))
    p.add_argument("--t-final", type=float, dest="t_final",
                   help="horizon [s] (default: the vehicle's default_horizon)")
    p.add_argument("--tol", type=float, help="rollout tolerance (default: the parking ball)")
    p.add_argument("--run-timeout", type=float, default=600.0, dest="run_timeout",
                   help="wall-clock budget per run [s] (default 600)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_atlas)
    return p
