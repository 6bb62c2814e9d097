"""The committed robustness leaderboard of the four MuJoCo vehicles (docs/robustness/leaderboard.md).

``python -m experiments.tables.leaderboard [--workers W] [--backend local|ray] [--address A]
[--systems S,...] [--report-only]`` runs ``experiments.atlas.atlas`` on each vehicle with its
default grid (every registered controller, every family that applies on MuJoCo and ``all``,
the magnitudes 0, 0.25, 0.5, 1, 1.5, 2), :data:`N_RUNS` runs per cell and the seed
:data:`SEED`, into ``docs/robustness/leaderboard/<system>/``, and writes the page from what is
on disk. Every atlas is resumed, so the command can be stopped (Ctrl-C, SIGTERM) and run again
until it is complete; a finished cell is never run twice, and the page says which cells are
still pending. ``--report-only`` writes the page without running anything.

The seed is the leaderboard's own: no test and no tuning of a controller used it, so the
rates are those of worlds nobody chose.

The page is generated from the cells only (:func:`page`): per vehicle the margins and scores
of every (controller, family), where the best thesis controller beats or loses to the best
baseline, and where each thesis controller breaks (the first magnitude whose success rate is
below ``MARGIN_RATE``). ``OUT/wall.json`` accumulates the wall time of the invocations that
ran cells, with their worker counts, for the cost statement of the page.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from experiments.atlas import LEADERBOARD, AtlasConfig, atlas, collect
from experiments.atlas_report import MARGIN_RATE, AtlasCell, AtlasResult, Score
from experiments.sweep import sigterm_interrupts
from experiments.sweep_table import TIMING, parse_lines, TIMING_COLUMNS

SEED = 271828
N_RUNS = 10
SYSTEMS = ("unicycle", "fwd_car", "trailer_robot", "fire_truck")
ROOT = Path(__file__).resolve().parents[2] / "docs" / "robustness"
OUT = ROOT / "leaderboard"
PAGE = ROOT / "leaderboard.md"
WALL = "wall.json"


def config(system: str, n: int = N_RUNS, seed: int = SEED) -> AtlasConfig:
    """The atlas of one vehicle on the leaderboard: the default grid on MuJoCo."""
    return AtlasConfig(system=system, n=n, seed=seed).resolved()


def thesis_controllers(system: str) -> set[str]:
    """The controllers of ``system`` that implement the thesis' strategies (the registry's
    ``guiding`` and ``interception`` families); the others are baselines."""
    import controllers as ctl

    return {p.name for p in ctl.pairs() if p.system == system
            and p.family in ("guiding", "interception")}


@dataclass
class VehicleBoard:
    """One vehicle's atlas as it stands: its result, the CPU seconds of its runs and the wall
    seconds of the invocations that ran them (with the workers of each)."""

    system: str
    result: AtlasResult | None
    cpu_seconds: float
    wall: list[dict]

    @property
    def cells(self) -> list[AtlasCell]:
        return self.result.cells if self.result else []

    @property
    def pending(self) -> int:
        return sum(c.pending for c in self.cells)


def _cpu_seconds(out: Path) -> float:
    total = 0.0
    for timing in out.glob(f"cells/*/*/*/{TIMING}"):
        lines = timing.read_text().splitlines()
        for r in parse_lines(lines, TIMING_COLUMNS, timing, unique_index=False):
            if r.get("cpu_time") not in (None, ""):
                total += float(r["cpu_time"])
    return total


def board(system: str, out: Path = OUT) -> VehicleBoard:
    """The board of ``system`` from ``out/<system>`` (``result`` ``None`` when not started)."""
    d = out / system
    if not (d / "atlas.json").exists():
        return VehicleBoard(system, None, 0.0, [])
    wall = json.loads((d / WALL).read_text()) if (d / WALL).exists() else []
    return VehicleBoard(system, collect(d), _cpu_seconds(d), wall)


def run(systems: Sequence[str], workers: int, backend: str = "local",
        address: str | None = None, out: Path = OUT, n: int = N_RUNS,
        seed: int = SEED) -> None:
    """Run (or resume) the atlas of every vehicle in ``systems``; the wall time of each
    invocation is appended to ``out/<system>/wall.json`` even when it is interrupted."""
    for system in systems:
        d = out / system
        start = time.perf_counter()
        try:
            atlas(config(system, n, seed), d, workers=workers, backend=backend,
                  address=address, resume=(d / "atlas.json").exists(), progress=True)
        finally:
            seconds = time.perf_counter() - start
            wall = json.loads((d / WALL).read_text()) if (d / WALL).exists() else []
            wall.append({"seconds": round(seconds, 1), "workers": workers, "backend": backend})
            (d / WALL).write_text(json.dumps(wall, indent=1) + "\n")


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 360 else f"{seconds:.0f} s"


def _margin_text(s: Score, magnitudes: Sequence[float]) -> str:
    return f"{s.margin:g}" if s.margin is not None else f"< {magnitudes[0]:g}"


def _breaks_at(cells: Sequence[AtlasCell]) -> str:
    """The first magnitude of a curve whose rate is below MARGIN_RATE, with that rate."""
    for c in sorted(cells, key=lambda c: c.magnitude):
        if c.pending:
            return "pending"
        if c.stopped:
            return f"{c.magnitude:g} (stopped)"
        if c.success_rate < MARGIN_RATE:
            return f"{c.magnitude:g} ({c.successes}/{c.n})"
    return "never on the grid"


def _against_baselines(system: str, cfg: AtlasConfig, thesis: set[str],
                       by: dict[tuple[str, str], Score], complete: set[tuple[str, str]]
                       ) -> list[str]:
    """The table of the best thesis controller against the best baseline per family (the
    best margin of each side, ties broken by the score), or the sentence that says the
    vehicle has no baseline."""
    baselines = [c for c in cfg.controllers if c not in thesis]
    if not baselines:
        return [f"**Thesis against baselines**: no baseline is registered for {system} (the "
                "baselines are laws of the unicycle and the car; docs/baselines.md), so its "
                "thesis controllers are ranked against each other only, in the tables above "
                "and below."]
    lines = ["**Thesis against baselines** (the best margin of each side; ties broken by "
             "the score):", "", "| family | best thesis controller | best baseline | verdict |",
             "|---|---|---|---|"]
    for f in cfg.families:
        sides = []
        for group in ([c for c in cfg.controllers if c in thesis], baselines):
            done = [by[(c, f)] for c in group if (c, f) in complete]
            if not done or len(done) < len(group):
                sides.append(None)
                continue
            sides.append(max(done, key=lambda s: (-1 if s.margin is None else s.margin,
                                                   s.score)))
        if None in sides:
            lines.append(f"| {f} | pending | pending | pending |")
            continue
        t, bl = sides
        key_t = (-1 if t.margin is None else t.margin, t.score)
        key_b = (-1 if bl.margin is None else bl.margin, bl.score)
        verdict = ("thesis ahead" if key_t > key_b else "baseline ahead" if key_t < key_b
                   else "tie")
        lines.append(f"| {f} | {t.controller}: margin {_margin_text(t, cfg.magnitudes)}, "
                     f"score {t.score:.2f} | {bl.controller}: margin "
                     f"{_margin_text(bl, cfg.magnitudes)}, score {bl.score:.2f} | {verdict} |")
    return lines


def _vehicle_section(b: VehicleBoard) -> list[str]:
    lines = [f"## {b.system}", ""]
    if b.result is None:
        return lines + ["Not started.", ""]
    cfg = b.result.config
    total = len(b.cells)
    runs = sum(c.n for c in b.cells)
    horizon = cfg.t_final if cfg.t_final is not None else cfg.cell(
        cfg.controllers[0], cfg.families[0], 0.0).scenario().t_final
    lines += [f"Horizon {horizon:g} s, {cfg.n} runs per cell, {runs} runs, CPU time "
              f"{_hours(b.cpu_seconds)}. Cells: {total - b.pending} of {total} done"
              + (f" ({b.pending} pending)." if b.pending else ".")
              + (f" Every cell: [{b.system}/{LEADERBOARD}](leaderboard/{b.system}/"
                 f"{LEADERBOARD}), plots in `leaderboard/{b.system}/plots/`."
                 if (b.result.out / LEADERBOARD).exists() else
                 f" The cells: `leaderboard/{b.system}/cells/`."), ""]
    thesis = thesis_controllers(b.system)
    by = {(s.controller, s.family): s for s in b.result.scores}
    complete = {(s.controller, s.family) for s in b.result.scores
                if not any(c.pending for c in b.cells
                           if (c.controller, c.family) == (s.controller, s.family))}
    lines += ["Margin (score) per (controller, family); `pending`: the curve is not finished.",
              "", "| controller | kind | " + " | ".join(cfg.families) + " |",
              "|---|---|" + "---|" * len(cfg.families)]
    for c in cfg.controllers:
        row = [(f"{_margin_text(by[(c, f)], cfg.magnitudes)} ({by[(c, f)].score:.2f})"
                if (c, f) in complete else "pending") for f in cfg.families]
        lines.append(f"| {c} | {'thesis' if c in thesis else 'baseline'} | "
                     + " | ".join(row) + " |")
    lines += ["", *_against_baselines(b.system, cfg, thesis, by, complete)]
    lines += ["", "**Where each thesis controller breaks** (the first magnitude with success "
              f"rate below {MARGIN_RATE:g}, successes / runs there):", "",
              "| controller | " + " | ".join(cfg.families) + " |",
              "|---|" + "---|" * len(cfg.families)]
    for c in cfg.controllers:
        if c not in thesis:
            continue
        row = [_breaks_at([x for x in b.cells if x.controller == c and x.family == f])
               for f in cfg.families]
        lines.append(f"| {c} | " + " | ".join(row) + " |")
    lines.append("")
    return lines


def _wall_text(wall: Sequence[dict]) -> str:
    """The wall time of the invocations, summed per (workers, backend)."""
    if not wall:
        return "no wall time yet"
    by: dict[tuple[int, str], float] = {}
    for w in wall:
        key = (w["workers"], w["backend"])
        by[key] = by.get(key, 0.0) + w["seconds"]
    parts = [f"{_hours(sec)} on {k} {backend} worker{'s' if k != 1 else ''}"
             for (k, backend), sec in sorted(by.items())]
    return (f"{_hours(sum(by.values()))} wall in {len(wall)} invocations ("
            + ", ".join(parts) + "; the machine was shared with other work, so the CPU "
            "time is the figure to scale from: on W idle cores an atlas takes about its CPU "
            "time / W)")


def page(boards: Sequence[VehicleBoard], n: int = N_RUNS, seed: int = SEED) -> str:
    """The Markdown of docs/robustness/leaderboard.md from the vehicles' boards."""
    cpu = sum(b.cpu_seconds for b in boards)
    wall = [w for b in boards for w in b.wall]
    pending = sum(b.pending for b in boards)
    started = [b for b in boards if b.result is not None]
    status = ("complete" if started and len(started) == len(boards) and not pending
              else f"in progress: {pending} cells pending"
              + (f", {len(boards) - len(started)} vehicles not started"
                 if len(started) < len(boards) else ""))
    lines = [
        "# The robustness leaderboard", "",
        "How far can the world differ from the model before a controller stops parking? "
        "For each MuJoCo vehicle, every registered controller (the thesis' strategies and the "
        "baselines) against every perturbation family at every magnitude of the grid "
        "(docs/robustness/atlas.md: the families, the magnitude axis in physical units, "
        "success, margin, score, early stop). Run i of a (family, magnitude) is the same "
        "world for every controller.", "",
        f"Seed {seed} (used by no test and no tuning), {n} runs per cell, parallel-parking "
        f"start, each vehicle's default horizon. Status: {status}.", "",
        "Generated by `python -m experiments.tables.leaderboard --workers 2` (resumable: run "
        "it again to continue). One vehicle by hand: `nhpark atlas --system S --n "
        f"{n} --seed {seed} --out DIR --workers 2`; on a Ray cluster: `nhpark atlas --system "
        f"S --n {n} --seed {seed} --out DIR --backend ray --address auto --workers W` "
        "(one run per CPU).", "",
        f"Cost so far: {_hours(cpu)} of CPU time in the runs; {_wall_text(wall)}.", "",
    ]
    for b in boards:
        lines += _vehicle_section(b)
    return "\n".join(lines)


def write_page(systems: Sequence[str] = SYSTEMS, out: Path = OUT, path: Path = PAGE,
               n: int = N_RUNS, seed: int = SEED) -> str:
    text = page([board(s, out) for s in systems], n, seed)
    path.write_text(text)
    return text


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--backend", default="local", choices=("local", "ray"))
    p.add_argument("--address")
    p.add_argument("--systems", default=",".join(SYSTEMS),
                   help="comma-separated vehicles (default: all four)")
    p.add_argument("--report-only", action="store_true", help="write the page only")
    args = p.parse_args(argv)
    systems = tuple(s.strip() for s in args.systems.split(",") if s.strip())
    unknown = [s for s in systems if s not in SYSTEMS]
    if unknown or not systems:
        p.error(f"unknown vehicle {', '.join(unknown) or '(none given)'}; valid: "
                f"{', '.join(SYSTEMS)}")
    code = 0
    if not args.report_only:
        try:
            with sigterm_interrupts():
                run(systems, args.workers, args.backend, args.address)
        except KeyboardInterrupt:
            print("leaderboard: interrupted; finished runs are kept, run again to continue",
                  file=sys.stderr)
            code = 130
    write_page()
    print(f"{PAGE}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
