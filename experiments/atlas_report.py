"""The scores and the leaderboard of a robustness atlas (``experiments.atlas``).

From the rows of each cell, :func:`cell_summary` computes the cell (:class:`AtlasCell`: the
success rate with its Wilson 95 % interval, statuses, medians), and :func:`scores` per
(controller, family) the :class:`Score` (``margin``: the largest grid magnitude up to which every
cell's success rate is at least :data:`MARGIN_RATE`; ``score``: the mean success rate over the
grid). :func:`stop_index` is the early-stop rule of a curve. :func:`leaderboard` writes the
Markdown of ``OUT/leaderboard.md`` and :func:`write_plots` the plots of ``OUT/plots/`` from an
:class:`AtlasResult`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from experiments.atlas_config import AtlasConfig, criterion_text
from experiments.report import wilson_interval

__all__ = ["AtlasCell", "AtlasResult", "MARGIN_RATE", "STOP_AFTER", "STOP_RATE", "Score",
           "cell_summary", "leaderboard", "margin", "scores", "stop_index", "success",
           "write_plots"]

MARGIN_RATE = 0.9
"""A cell counts towards the margin when its success rate is at least this."""
STOP_RATE = 0.1
STOP_AFTER = 2
"""A curve stops after this many consecutive magnitudes with success rate below STOP_RATE."""

_DPI = 80


@dataclass
class AtlasCell:
    """One (controller, family, magnitude): its rows' counts and statistics.

    ``success_rate`` is ``successes / n`` (``None`` for a stopped cell, which has no rows),
    ``ci_low`` / ``ci_high`` its Wilson 95 % interval, ``converged`` the runs with status
    ``converged``, the medians over the finite values (``t_converged``: converged runs).
    ``timeouts`` splits the ``timeout`` runs into progressing and stalled. A ``pending`` cell
    is one an interrupted atlas has not finished yet (no statistics, like a stopped one)."""

    controller: str
    family: str
    magnitude: float
    n: int
    converged: int
    successes: int
    success_rate: float | None
    ci_low: float | None
    ci_high: float | None
    median_final_error: float | None
    median_t_converged: float | None
    stopped: bool = False
    pending: bool = False
    statuses: dict[str, int] = field(default_factory=dict)
    timeouts: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in (
            "controller", "family", "magnitude", "n", "converged", "success_rate", "ci_low",
            "ci_high", "median_final_error", "median_t_converged", "successes", "stopped",
            "pending", "statuses", "timeouts")}


@dataclass
class Score:
    """One (controller, family): ``margin`` (largest grid magnitude up to which every cell has
    success rate >= MARGIN_RATE; ``None``: not even the smallest) and ``score`` (mean success
    rate over the grid, stopped cells 0)."""

    controller: str
    family: str
    margin: float | None
    score: float
    stopped_at: float | None = None

    def to_json(self) -> dict:
        return asdict(self)


def _median(values: Sequence[float | None]) -> float | None:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return float(np.median(v)) if v else None


def success(row: Mapping[str, Any]) -> bool:
    """The pose criterion of a row (``parked``: positions and angles modulo 2π within the
    parking tolerance at the end)."""
    return row.get("parked") is True


def cell_summary(controller: str, family: str, magnitude: float,
                 rows: Sequence[Mapping[str, Any]] | None, pending: bool = False) -> AtlasCell:
    """The cell of ``rows`` (``None``: a cell the early stop did not run, or with ``pending``
    one not finished yet)."""
    if rows is None:
        return AtlasCell(controller, family, magnitude, 0, 0, 0, None, None, None, None, None,
                         stopped=not pending, pending=pending)
    n = len(rows)
    k = sum(success(r) for r in rows)
    lo, hi = wilson_interval(k, n)
    statuses: dict[str, int] = {}
    timeouts: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        if r["status"] == "timeout":
            key = r.get("progress") or "unknown"
            timeouts[key] = timeouts.get(key, 0) + 1
    return AtlasCell(
        controller, family, float(magnitude), n,
        converged=statuses.get("converged", 0), successes=k,
        success_rate=k / n if n else None, ci_low=lo if n else None, ci_high=hi if n else None,
        median_final_error=_median([r.get("final_error") for r in rows]),
        median_t_converged=_median([r.get("t_converged") for r in rows
                                    if r["status"] == "converged"]),
        statuses=dict(sorted(statuses.items())), timeouts=dict(sorted(timeouts.items())))


def stop_index(rates: Sequence[float]) -> int | None:
    """The index of the first magnitude the early stop skips, given the success rates of the
    magnitudes run so far in increasing order (``None``: go on)."""
    low = 0
    for i, r in enumerate(rates):
        low = low + 1 if r < STOP_RATE else 0
        if low >= STOP_AFTER:
            return i + 1
    return None


def margin(magnitudes: Sequence[float], rates: Sequence[float | None]) -> float | None:
    """The largest grid magnitude up to which every cell's rate is >= MARGIN_RATE (a stopped
    cell, ``None``, fails)."""
    best = None
    for m, r in zip(magnitudes, rates):
        if r is None or r < MARGIN_RATE:
            break
        best = float(m)
    return best


def scores(cells: Sequence[AtlasCell]) -> list[Score]:
    """A :class:`Score` per (controller, family) of ``cells``, in their order."""
    keys: dict[tuple[str, str], list[AtlasCell]] = {}
    for c in cells:
        keys.setdefault((c.controller, c.family), []).append(c)
    out = []
    for (ctl, fam), cs in keys.items():
        cs = sorted(cs, key=lambda c: c.magnitude)
        rates = [c.success_rate for c in cs]
        stopped = [c.magnitude for c in cs if c.stopped]
        out.append(Score(ctl, fam, margin([c.magnitude for c in cs], rates),
                         float(np.mean([r if r is not None else 0.0 for r in rates])),
                         stopped[0] if stopped else None))
    return out


@dataclass
class AtlasResult:
    """What ``experiments.atlas.atlas`` did: the directory, the cells, the scores, runs added,
    seconds."""

    out: Path
    config: AtlasConfig
    cells: list[AtlasCell]
    scores: list[Score]
    ran: int
    wall_time: float
    plots: list[Path] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"system": self.config.system, "out": str(self.out),
                "criterion": criterion_text(self.config),
                "cells": [c.to_json() for c in self.cells],
                "scores": [s.to_json() for s in self.scores],
                "ran": self.ran, "wall_time": self.wall_time}


def _fmt_rate(c: AtlasCell) -> str:
    if c.stopped:
        return "stopped"
    if c.pending:
        return "pending"
    return f"{c.successes}/{c.n} [{c.ci_low:.2f}, {c.ci_high:.2f}]"


def _fmt_margin(s: Score, cfg: AtlasConfig) -> str:
    return f"{s.margin:g}" if s.margin is not None else f"< {cfg.magnitudes[0]:g}"


def leaderboard(result: AtlasResult) -> str:
    """The Markdown of ``leaderboard.md``."""
    cfg = result.config
    horizon = cfg.t_final if cfg.t_final is not None else cfg.cell(
        cfg.controllers[0], cfg.families[0], 0.0).scenario().t_final
    by = {(s.controller, s.family): s for s in result.scores}
    mean = {c: float(np.mean([by[(c, f)].score for f in cfg.families])) for c in cfg.controllers}
    order = sorted(cfg.controllers, key=lambda c: (-mean[c], c))
    lines = [
        f"# Robustness atlas: {cfg.system}", "",
        f"`nhpark atlas --system {cfg.system} --n {cfg.n} --seed {cfg.seed}` on {cfg.env}, "
        f"case `{cfg.case}`, horizon {horizon:g} s, magnitudes "
        f"{', '.join(f'{m:g}' for m in cfg.magnitudes)} (docs/robustness/atlas.md). Run i of a "
        f"(family, magnitude) is the same draw for every controller.", "",
        f"Criterion: {criterion_text(cfg)}. Rates with Wilson 95 % intervals.", "",
        f"Margin: the largest magnitude up to which every cell has success rate >= "
        f"{MARGIN_RATE:g}. Score: the mean success rate over the grid. Early stop: after "
        f"{STOP_AFTER} consecutive magnitudes below {STOP_RATE:.0%} success the larger "
        f"magnitudes are not run (`stopped`, counted as 0 in the score).", "",
        "## Margins (score)", "",
        "| controller | " + " | ".join(cfg.families) + " | mean score |",
        "|---|" + "---|" * (len(cfg.families) + 1),
    ]
    for c in order:
        cells = [f"{_fmt_margin(by[(c, f)], cfg)} ({by[(c, f)].score:.2f})"
                 for f in cfg.families]
        lines.append(f"| {c} | " + " | ".join(cells) + f" | {mean[c]:.2f} |")
    lines += ["", "## Success per magnitude", ""]
    cell = {(x.controller, x.family, x.magnitude): x for x in result.cells}
    for f in cfg.families:
        lines += [f"### {f}", "",
                  "| controller | " + " | ".join(f"m = {m:g}" for m in cfg.magnitudes)
                  + " | timeouts (progressing / stalled) |",
                  "|---|" + "---|" * (len(cfg.magnitudes) + 1)]
        for c in order:
            row = [cell[(c, f, m)] for m in cfg.magnitudes]
            prog = sum(x.timeouts.get("progressing", 0) for x in row)
            stall = sum(x.timeouts.get("stalled", 0) for x in row)
            lines.append(f"| {c} | " + " | ".join(_fmt_rate(x) for x in row)
                         + f" | {prog} / {stall} |")
        plot = f"plots/{f}.png"
        if any(p.name == f"{f}.png" for p in result.plots):
            lines += ["", f"![{f}]({plot})"]
        lines.append("")
    if any(p.name == "margins.png" for p in result.plots):
        lines += ["![margins](plots/margins.png)", ""]
    return "\n".join(lines)


def write_plots(result: AtlasResult, directory: Path) -> list[Path]:
    """The plots of ``OUT/plots/`` (see ``experiments.atlas``): per family, success rate
    against magnitude with Wilson 95 % bands; the controller x family heat map of margins."""
    from experiments.report import _pyplot

    plt = _pyplot()
    cfg = result.config
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in cfg.families:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for c in cfg.controllers:
            cs = [x for x in result.cells if x.controller == c and x.family == f
                  and not x.stopped]
            if not cs:
                continue
            m = [x.magnitude for x in cs]
            line, = ax.plot(m, [x.success_rate for x in cs], marker="o", label=c)
            ax.fill_between(m, [x.ci_low for x in cs], [x.ci_high for x in cs],
                            color=line.get_color(), alpha=0.15)
        ax.axhline(MARGIN_RATE, color="k", lw=0.6, ls=":")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("magnitude (0 nominal, 0.5 moderate, 1 max)")
        ax.set_ylabel("success rate (band: Wilson 95 %)")
        ax.set_title(f"{cfg.system}: {f} (n = {cfg.n} per point)")
        ax.legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        path = directory / f"{f}.png"
        fig.savefig(path, dpi=_DPI)
        plt.close(fig)
        paths.append(path)
    by = {(s.controller, s.family): s for s in result.scores}
    top = cfg.magnitudes[-1] if cfg.magnitudes[-1] > 0 else 1.0
    # no margin at all is drawn below zero, apart from a margin of 0 (nominal only)
    grid = np.array([[by[(c, f)].margin if by[(c, f)].margin is not None else -0.25 * top
                      for f in cfg.families] for c in cfg.controllers], dtype=float)
    fig, ax = plt.subplots(figsize=(max(4.8, 2.4 + 0.8 * len(cfg.families)),
                                    max(2.6, 1.4 + 0.4 * len(cfg.controllers))))
    im = ax.imshow(grid, cmap="viridis", vmin=-0.25 * top, vmax=top, aspect="auto")
    for i, c in enumerate(cfg.controllers):
        for j, f in enumerate(cfg.families):
            ax.text(j, i, _fmt_margin(by[(c, f)], cfg), ha="center", va="center",
                    color="w" if grid[i, j] < 0.5 * top else "k", fontsize=7)
    ax.set_xticks(range(len(cfg.families)), cfg.families, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(cfg.controllers)), cfg.controllers, fontsize=8)
    fig.colorbar(im, ax=ax, label="margin (magnitude)")
    ax.set_title(f"{cfg.system}: margins", fontsize=9)
    fig.tight_layout()
    path = directory / "margins.png"
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    paths.append(path)
    return paths
