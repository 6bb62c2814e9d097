"""The robustness report of one or more sweeps: success rates, error distributions, plots.

``report(DIR)`` reads every sweep under ``DIR`` (``DIR`` itself, or its sub-directories, each
holding ``sweep.json`` and ``results.csv`` from ``experiments.sweep``). A *cell* is one
vehicle × controller × perturbation family (and strength, case, env). For every cell it gives

* the success rate — runs whose status is ``converged`` (the environment's stopping rule:
  ``||x|| <= tol`` held, 2 cm on MuJoCo) — with its 95 % Wilson score interval, and the
  "parked" rate (every position within 2 cm and every angle within 1° at the end);
* the distributions of the final position error of the reference point, the heading error
  and the largest angle error (median, 90th percentile, max; histograms);
* the final error against the perturbation's main parameter (a scatter plot);
* next to it, the ideal-model result: the same scenario, unperturbed, on the kinematic
  backend (run once per cell) — what the thesis' controller achieves where its assumptions
  hold (Rehman 1997: dead-beat parking, Chapters 2-3; exponential rates, Chapter 4).

Writes ``DIR/report.md`` and ``DIR/plots/*.png`` (matplotlib, Agg backend) and returns the
Markdown, which ``nhpark report DIR`` also prints.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from experiments import sweep as sweeps
from experiments.sweep_run import spec_errors

# Plots are committed with the CI-sized report (docs/robustness/): small but legible.
_DPI = 80

__all__ = ["Cell", "IdealResult", "Report", "wilson_interval", "find_sweeps", "cells",
           "report", "add_report_parser"]

Z95 = 1.959963984540054  # two-sided 95 % standard normal quantile


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``:
    ``(p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)``. Unlike the normal
    approximation it stays inside [0, 1] and is not degenerate at 0 or n successes, which
    small seeded sweeps (10-20 runs) often give. ``(0, 1)`` for ``n = 0``."""
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class IdealResult:
    """The unperturbed scenario on the kinematic backend."""

    status: str
    final_error: float | None
    position_error: float | None
    heading_error_deg: float | None
    t_converged: float | None
    reason: str


@dataclass
class Cell:
    """One sweep's rows and what the report says about them."""

    directory: Path
    config: sweeps.SweepConfig
    rows: list[dict]
    ideal: IdealResult | None = None

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def label(self) -> str:
        c = self.config
        level = c.strength if c.magnitude is None else f"magnitude {c.magnitude:g}"
        return (f"{c.system} / {c.controller} / {c.family} ({level})"
                f"{'' if c.case is None else ' / ' + c.case}{'' if c.env == 'mujoco' else ' / ' + c.env}")

    @property
    def slug(self) -> str:
        c = self.config
        level = c.strength if c.magnitude is None else f"m{c.magnitude:g}"
        text = f"{c.system}-{c.controller}-{c.family}-{level}-{c.case or 'default'}-{c.env}"
        return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)

    def count(self, predicate) -> int:
        return sum(1 for r in self.rows if predicate(r))

    @property
    def successes(self) -> int:
        return self.count(lambda r: r["status"] == "converged")

    @property
    def parked(self) -> int:
        return self.count(lambda r: r["parked"] is True)

    def statuses(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r["status"]] = out.get(r["status"], 0) + 1
        return dict(sorted(out.items(), key=lambda kv: (-kv[1], kv[0])))

    def values(self, column: str) -> np.ndarray:
        return np.array([r[column] for r in self.rows if r.get(column) is not None], dtype=float)

    def reasons(self, limit: int = 3) -> list[tuple[str, int]]:
        """The most frequent reasons of runs that did not converge (numbers masked, so that
        one failure mode counts once)."""
        counts: dict[str, int] = {}
        for r in self.rows:
            if r["status"] == "converged":
                continue
            key = f"{r['status']}: " + re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", r["reason"] or "")
            counts[key] = counts.get(key, 0) + 1
        return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:limit]


@dataclass
class Report:
    """What :func:`report` wrote."""

    markdown: str
    path: Path
    plots: list[Path] = field(default_factory=list)
    cells: list[Cell] = field(default_factory=list)


# -- reading ------------------------------------------------------------------------------


def find_sweeps(directory: str | Path) -> list[Path]:
    """``directory`` if it holds a sweep, else every sub-directory (any depth) that does,
    in sorted order; the cells of an atlas below ``directory`` (a directory with an
    ``atlas.json``, ``experiments.atlas``) are left out, as the atlas reports them itself,
    unless ``directory`` is inside that atlas."""
    root = Path(directory)
    if not root.is_dir():
        raise sweeps.SweepError(f"{root} is not a directory")
    if (root / sweeps.MANIFEST).exists():
        return [root]

    from experiments.atlas_config import MANIFEST as ATLAS_MANIFEST

    def in_atlas(sweep_dir: Path) -> bool:
        q = sweep_dir.parent
        while q != root:
            if (q / ATLAS_MANIFEST).exists():
                return True
            q = q.parent
        return False

    found = sorted(p.parent for p in root.rglob(sweeps.MANIFEST) if not in_atlas(p.parent))
    if not found:
        raise sweeps.SweepError(f"no sweep under {root} (no {sweeps.MANIFEST}); run "
                                f"`nhpark sweep ... --out {root}/NAME` first")
    return found


def cells(directory: str | Path, ideal: bool = True) -> list[Cell]:
    """The cells of every sweep under ``directory``, with the ideal-model result if asked."""
    out = []
    cache: dict[str, IdealResult] = {}
    for d in find_sweeps(directory):
        cell = Cell(d, sweeps.read_manifest(d), sweeps.read_table(d))
        if ideal:
            key = json.dumps({k: v for k, v in cell.config.to_dict().items()
                              if k in ("system", "controller", "case", "t_final", "params")},
                             sort_keys=True)
            if key not in cache:
                cache[key] = ideal_result(cell.config)
            cell.ideal = cache[key]
        out.append(cell)
    return out


def ideal_result(config: sweeps.SweepConfig) -> IdealResult:
    """The sweep's scenario, unperturbed, on the kinematic backend (its own tolerance)."""
    from dataclasses import replace

    from experiments import runner

    kin = replace(config, env="kinematic", tol=None)
    scenario = kin.scenario()
    result = runner.execute(scenario)
    s = result.summary()
    _, pos, heading, _ = spec_errors(_system(config.system), s["final_state"])
    return IdealResult(s["status"], s["final_error"], pos, heading, s["t_converged"],
                       s["reason"])


def _system(name: str):
    from envs import systems

    return systems.get(name)


# -- formatting ---------------------------------------------------------------------------


def _fmt(v: float | None, unit: str = "", digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}g}{unit}"


def _pct(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    rate = k / n if n else math.nan
    return f"{k}/{n} = {100 * rate:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _dist(values: np.ndarray, unit: str, scale: float = 1.0) -> str:
    if values.size == 0:
        return "—"
    v = values * scale
    return (f"{_fmt(float(np.median(v)))} / {_fmt(float(np.quantile(v, 0.9)))} / "
            f"{_fmt(float(np.max(v)))}{unit}")


def _ideal_text(ideal: IdealResult | None) -> str:
    if ideal is None:
        return "—"
    t = f", t = {ideal.t_converged:.3g} s" if ideal.t_converged is not None else ""
    return f"{ideal.status}, ‖x‖ = {_fmt(ideal.final_error)}{t}"


def _driver(record: Mapping[str, Any] | None) -> tuple[str, float] | None:
    """The perturbation's main scalar, for the scatter plot (``None`` if it has none)."""
    if not record:
        return None
    family = record.get("family")
    if family == "friction":
        return "friction scale", float(record["friction_scale"])
    if family == "wheel_friction":
        return "smallest wheel friction scale", min(record["wheel_friction_scale"].values())
    if family == "mass":
        first = next(iter(record["body_mass_scale"]))
        return f"{first} mass scale", float(record["body_mass_scale"][first])
    if family == "wheel_radius":
        s = list(record["wheel_radius_scale"].values())
        return "wheel radius spread (max - min)", max(s) - min(s)
    if family == "actuator":
        return "largest input lag [ms]", 1000 * max(record["input_lag"])
    if family in ("delay", "all") and "delay_periods" in record:
        return "delay [control periods]", float(record["delay_periods"])
    if family == "initial":
        return "start offset norm", float(np.linalg.norm(record["x0_offset"]))
    return None


# -- plots --------------------------------------------------------------------------------


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot_rates(cs: Sequence[Cell], path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 0.55 * len(cs) + 1.6))
    y = np.arange(len(cs))[::-1]
    for yk, c in zip(y, cs):
        for k, offset, color, name in ((c.successes, 0.15, "tab:blue", "converged"),
                                       (c.parked, -0.15, "tab:green", "parked (2 cm, 1°)")):
            p = k / c.n if c.n else 0.0
            lo, hi = wilson_interval(k, c.n)
            ax.barh(yk + offset, p, height=0.28, color=color, alpha=0.8,
                    label=name if yk == y[0] else None)
            ax.errorbar(p, yk + offset, xerr=[[max(0.0, p - lo)], [max(0.0, hi - p)]], fmt="none", ecolor="k",
                        capsize=3, lw=1)
        if c.ideal is not None:
            ax.plot(1.0 if c.ideal.status == "converged" else 0.0, yk, marker="*", ms=11,
                    color="tab:orange", ls="none", label="ideal model" if yk == y[0] else None)
    ax.set_yticks(y, [f"{c.label}  (n={c.n})" for c in cs], fontsize=8)
    ax.set_xlim(0, 1.05)
    ax.set_xlabel("success rate (bars: 95 % Wilson interval)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title("Robustness: success rate per cell")
    _save(fig, path)
    plt.close(fig)


def _save(fig, path: Path) -> None:
    """Write ``fig`` with a bounding box around everything drawn: long row labels and legends
    outside the axes are never cut."""
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI, bbox_inches="tight", pad_inches=0.1)


_HIST_BINS = 20
_HIST_FLOOR = 1e-6  # errors below this are drawn at it (the ideal model's are round-off)
_MIN_DECADES = 0.5


def _hist_bins(values: np.ndarray, marks: Sequence[float]) -> np.ndarray:
    """Log-spaced bin edges over everything the axis shows (the values and the marked
    levels), so that every bar is ``1 / _HIST_BINS`` of the axis wide however the values
    cluster; at least ``_MIN_DECADES`` wide around a single value."""
    levels = np.log10(np.maximum(np.concatenate([values, np.asarray(marks, dtype=float)]),
                                 _HIST_FLOOR))
    lo, hi = float(levels.min()), float(levels.max())
    if hi - lo < _MIN_DECADES:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - _MIN_DECADES / 2, mid + _MIN_DECADES / 2
    pad = 0.04 * (hi - lo)
    return np.logspace(lo - pad, hi + pad, _HIST_BINS + 1)


def _hist(ax, values: np.ndarray, spec: float | None, ideal: float | None, xlabel: str) -> None:
    finite = values[np.isfinite(values)]
    floor = _HIST_FLOOR
    marks = [m for m in (spec, ideal) if m is not None and math.isfinite(m)]
    if finite.size:
        v = np.maximum(finite, floor)
        bins = _hist_bins(v, marks)
        ax.hist(v, bins=bins, color="tab:blue", alpha=0.8)
        ax.set_xscale("log")
        ax.set_xlim(bins[0], bins[-1])
    if spec is not None:
        ax.axvline(spec, color="tab:red", ls="--", lw=1, label="spec")
    if ideal is not None and math.isfinite(ideal):
        ax.axvline(max(ideal, floor), color="tab:orange", lw=1.5, label="ideal model")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("runs")
    ax.legend(fontsize=7)


def _plot_cell(c: Cell, path: Path) -> None:
    plt = _pyplot()
    drivers = [(_driver(r["perturbation"]), r) for r in c.rows]
    have_driver = any(d is not None for d, _ in drivers)
    fig, axes = plt.subplots(1, 3 if have_driver else 2, figsize=(12 if have_driver else 8, 3.4))
    ideal = c.ideal
    parked = _system(c.config.system).parking_tolerance
    _hist(axes[0], c.values("position_error"), parked.position,
          ideal.position_error if ideal else None, "final position error [m]")
    _hist(axes[1], c.values("heading_error_deg"), parked.angle_deg,
          ideal.heading_error_deg if ideal else None, "final heading error [deg]")
    if have_driver:
        ax = axes[2]
        label = next(d for d, _ in drivers if d is not None)[0]
        for ok, color, name in ((True, "tab:green", "converged"), (False, "tab:red", "other")):
            pts = [(d[1], r["position_error"]) for d, r in drivers
                   if d is not None and r["position_error"] is not None
                   and (r["status"] == "converged") == ok]
            if pts:
                xs, ys = zip(*pts)
                ax.scatter(xs, np.maximum(ys, 1e-6), s=14, color=color, label=name)
        ax.set_yscale("log")
        ax.axhline(parked.position, color="tab:red", ls="--", lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("final position error [m]")
        ax.legend(fontsize=7)
    fig.suptitle(f"{c.label}: {c.successes}/{c.n} converged", fontsize=10)
    _save(fig, path)
    plt.close(fig)


# -- the report ---------------------------------------------------------------------------


def markdown(cs: Sequence[Cell], directory: Path, plots: Mapping[str, str]) -> str:
    """The report's Markdown (plot paths relative to ``directory``)."""
    lines = [
        "# Robustness report",
        "",
        f"Sweeps under `{directory}` ({len(cs)} cell{'s' if len(cs) != 1 else ''}). "
        "Regenerate with `nhpark report DIR` (docs/robustness.md).",
        "",
        "Success = status `converged` (‖x‖ ≤ tol held; on MuJoCo a sweep's default tol is "
        "the largest ball inside the parking box, 1° = 0.01745). Parked = every "
        "position within 2 cm and every angle within 1° at the end. Rates with 95 % Wilson "
        "intervals. Errors: median / 90th percentile / max over the runs. Ideal model: the "
        "same scenario, unperturbed, on the kinematic backend.",
        "",
        "| cell | n | success | parked | position error [m] | heading error [deg] | "
        "statuses | ideal model |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cs:
        statuses = ", ".join(f"{k} {v}" for k, v in c.statuses().items())
        progress = [r.get("progress") for r in c.rows if r["status"] == "timeout"]
        if any(progress):  # slow and stuck timeouts told apart (sweep column `progress`)
            statuses += (f" (timeouts: {progress.count('progressing')} progressing, "
                         f"{progress.count('stalled')} stalled)")
        lines.append(
            f"| {c.label} | {c.n} | {_pct(c.successes, c.n)} | {_pct(c.parked, c.n)} | "
            f"{_dist(c.values('position_error'), '')} | "
            f"{_dist(c.values('heading_error_deg'), '')} | {statuses} | {_ideal_text(c.ideal)} |")
    if "rates" in plots:
        lines += ["", f"![success rates]({plots['rates']})"]
    for c in cs:
        cfg = c.config
        lines += [
            "", f"## {c.label}", "",
            f"Sweep `{c.directory}`: n = {cfg.n}, seed = {cfg.seed}, env = {cfg.env}, "
            f"t_final = {cfg.t_final if cfg.t_final is not None else 'default'}, "
            f"{len(c.rows)} rows.",
            "",
            f"- success: {_pct(c.successes, c.n)}; parked: {_pct(c.parked, c.n)}",
            f"- largest angle error [deg]: {_dist(c.values('max_angle_error_deg'), '')}",
            f"- time to converge [s] (converged runs): "
            f"{_dist(np.array([r['t_converged'] for r in c.rows if r['status'] == 'converged' and r['t_converged'] is not None], dtype=float), '')}",
            f"- ideal model: {_ideal_text(c.ideal)}"
            + (f" — {c.ideal.reason}" if c.ideal is not None else ""),
        ]
        reasons = c.reasons()
        if reasons:
            lines.append("- most frequent failures: " + "; ".join(
                f"{k} (×{v})" for k, v in reasons))
        if c.slug in plots:
            lines += ["", f"![{c.label}]({plots[c.slug]})"]
    return "\n".join(lines) + "\n"


def report(directory: str | Path, ideal: bool = True) -> Report:
    """Write ``directory/report.md`` and ``directory/plots/*.png`` for every sweep under
    ``directory`` (see the module docstring); returns what was written."""
    root = Path(directory)
    cs = cells(root, ideal=ideal)
    plot_dir = root / "plots"
    plot_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    rel: dict[str, str] = {}
    rates = plot_dir / "success_rates.png"
    _plot_rates(cs, rates)
    written.append(rates)
    rel["rates"] = str(rates.relative_to(root))
    for c in cs:
        if not c.rows:
            continue
        path = plot_dir / f"{c.slug}.png"
        _plot_cell(c, path)
        written.append(path)
        rel[c.slug] = str(path.relative_to(root))
    text = markdown(cs, root, rel)
    out = root / "report.md"
    out.write_text(text)
    return Report(text, out, written, cs)


# -- CLI ----------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:
    """``nhpark report DIR``: print the Markdown, write it and the plots; 2 on bad input."""
    try:
        result = report(args.directory, ideal=not args.no_ideal)
    except sweeps.SweepError as exc:
        print(f"nhpark: error: {exc}", file=sys.stderr)
        return 2
    print(result.markdown)
    print(f"wrote {result.path} and {len(result.plots)} plot(s) in {result.path.parent / 'plots'}",
          file=sys.stderr)
    return 0


def add_report_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``nhpark report DIR`` (``func`` default: :func:`cmd_report`)."""
    p = subparsers.add_parser(
        "report", help="robustness report of sweeps (Markdown + plots)",
        description="Success rates (Wilson 95 % intervals) and error distributions per cell "
                    "of the sweeps under DIR, next to the ideal-model result; writes "
                    "DIR/report.md and DIR/plots/*.png.")
    p.add_argument("directory", metavar="DIR", help="a sweep directory or a directory of sweeps")
    p.add_argument("--no-ideal", action="store_true", dest="no_ideal",
                   help="skip the ideal-model runs")
    p.set_defaults(func=cmd_report)
    return p
