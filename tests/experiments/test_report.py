"""`nhpark report`: Wilson intervals, per-cell statistics from the sweep table, the ideal-model
reference, and the Markdown and PNG files it writes."""

from __future__ import annotations

import argparse
import json
import math

import pytest
from scipy.stats import binomtest

from experiments import report as R
from experiments import sweep as S
from experiments import sweep_run, sweep_table

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (7, 10), (10, 10), (1, 20), (19, 20),
                                  (50, 100)])
def test_wilson_interval_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = R.wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-12)
    assert hi == pytest.approx(ci.high, abs=1e-12)


def test_wilson_interval_edges():
    assert R.wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = R.wilson_interval(10, 10)
    assert hi == pytest.approx(1.0, abs=1e-15)
    assert lo == pytest.approx(10 / (10 + R.Z95**2))  # n / (n + z²)
    with pytest.raises(ValueError):
        R.wilson_interval(3, 2)


def _synthetic_sweep(out, statuses, errors, progress=None):
    """A sweep directory in the sweep's own format, with chosen statuses and final states."""
    cfg = S.SweepConfig(system="unicycle", controller="guiding", family="friction",
                        n=len(statuses), seed=1, case="parallel")
    out.mkdir(parents=True)
    (out / S.MANIFEST).write_text(json.dumps({"config": cfg.to_dict(),
                                              "columns": list(S.COLUMNS)}))
    lines = [",".join(S.COLUMNS) + "\n"]
    system = __import__("envs.systems", fromlist=["get"]).get("unicycle")
    for i, (status, (th, x, y)) in enumerate(zip(statuses, errors)):
        parked, pos, heading, max_angle = sweep_run.spec_errors(system, [th, x, y])
        row = {c: None for c in S.COLUMNS}
        row.update(index=i, system="unicycle", controller="guiding", case="parallel",
                   env="mujoco", family="friction", strength="moderate", seed=1,
                   x0=[0.0, 0.0, 0.5], perturbation={"family": "friction",
                                                      "friction_scale": 0.6 + 0.05 * i},
                   status=status, reason=f"{status} at t = {i}.5", parked=parked,
                   final_error=math.sqrt(th * th + x * x + y * y), position_error=pos,
                   heading_error_deg=heading, max_angle_error_deg=max_angle,
                   final_state=[th, x, y], n_switches=1, cusps=0, n_samples=10,
                   t_converged=5.0 + i if status == "converged" else None,
                   progress=None if progress is None else progress[i])
        lines.append(sweep_table.format_line(row, S.COLUMNS))
    (out / S.RESULTS).write_text("".join(lines))
    return cfg


def test_cell_statistics_from_a_known_table(tmp_path):
    statuses = ["converged"] * 7 + ["timeout"] * 2 + ["controller_failure"]
    # Seven parked (3 mm, 0.2 deg), one converged but 1.5 deg off in heading, two far away.
    errors = [(math.radians(0.2), 0.003, 0.0)] * 6 + [(math.radians(1.5), 0.001, 0.0)] + \
             [(0.0, 0.3, 0.4)] * 2 + [(0.0, 0.0, 0.5)]
    _synthetic_sweep(tmp_path / "s", statuses, errors)
    (cell,) = R.cells(tmp_path, ideal=False)
    assert cell.n == 10 and cell.successes == 7 and cell.parked == 6
    assert cell.statuses() == {"converged": 7, "timeout": 2, "controller_failure": 1}
    # Reasons are grouped with their numbers masked.
    assert cell.reasons()[0] == ("timeout: timeout at t = #", 2)
    result = R.report(tmp_path, ideal=False)
    md = result.markdown
    lo, hi = R.wilson_interval(7, 10)  # 0.397 .. 0.892
    assert md == (tmp_path / "report.md").read_text()
    assert f"7/10 = 70 % [{100 * lo:.0f}, {100 * hi:.0f}]" in md
    assert "7/10 = 70 % [40, 89]" in md
    assert "6/10 = 60 % [31, 83]" in md
    assert "0.003 / 0.5 / 0.5" in md  # position error median / p90 / max [m]


@pytest.mark.slow
def test_report_of_a_real_sweep_writes_markdown_plots_and_the_ideal_model(tmp_path, capsys):
    cfg = S.SweepConfig(system="unicycle", controller="guiding", family="actuator", n=4,
                        seed=2, case="parallel", t_final=10.0)
    S.sweep(cfg, tmp_path / "guiding-actuator", workers=2, progress=False)
    parser = argparse.ArgumentParser(prog="nhpark")
    R.add_report_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["report", str(tmp_path)])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    md = (tmp_path / "report.md").read_text()
    assert printed.strip() == md.strip()
    assert "| unicycle / guiding / actuator (moderate) / parallel | 4 |" in md
    # The ideal model parks the parallel start dead-beat (thesis §2.5: the rectified-form
    # strategy reaches the set point in finitely many switches).
    (cell,) = R.cells(tmp_path)
    assert cell.ideal.status == "converged" and cell.ideal.final_error <= 1e-6
    assert "ideal model: converged" in md
    plots = sorted((tmp_path / "plots").glob("*.png"))
    assert [p.name for p in plots] == [
        "success_rates.png", "unicycle-guiding-actuator-moderate-parallel-mujoco.png"]
    for p in plots:
        data = p.read_bytes()
        assert data[:8] == PNG and len(data) > 10_000
        assert f"]({p.relative_to(tmp_path)})" in md


def test_report_of_a_directory_without_sweeps_is_a_clear_error(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="nhpark")
    R.add_report_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["report", str(tmp_path)])
    assert args.func(args) == 2
    assert "no sweep under" in capsys.readouterr().err


def test_the_report_tells_progressing_from_stalled_timeouts(tmp_path):
    statuses = ["converged", "timeout", "timeout", "timeout"]
    errors = [(0.0, 0.001, 0.0), (0.0, 0.1, 0.0), (0.0, 0.2, 0.0), (0.0, 0.3, 0.0)]
    progress = [None, "progressing", "stalled", "stalled"]
    _synthetic_sweep(tmp_path / "s", statuses, errors, progress)
    md = R.report(tmp_path, ideal=False).markdown
    assert "timeout 3, converged 1 (timeouts: 1 progressing, 2 stalled)" in md


def test_find_sweeps_leaves_out_the_cells_of_an_atlas_below(tmp_path):
    """An atlas reports its own cells (experiments.atlas); a report of the directory that
    holds it and other sweeps is of the other sweeps, unless it is asked for the atlas."""
    from experiments.report import find_sweeps

    for d in ("sweep-a", "sweep-b", "atlas/cells/guiding/noise/m0"):
        (tmp_path / d).mkdir(parents=True)
        (tmp_path / d / "sweep.json").write_text("{}")
    (tmp_path / "atlas" / "atlas.json").write_text("{}")
    assert find_sweeps(tmp_path) == [tmp_path / "sweep-a", tmp_path / "sweep-b"]
    assert find_sweeps(tmp_path / "atlas") == [tmp_path / "atlas/cells/guiding/noise/m0"]
