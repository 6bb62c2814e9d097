"""`nhpark atlas`: a tiny leaderboard on the ideal unicycle model (a few runs, short horizons):
every controller sees the same draw for a run index, one CSV row per run, margins and scores as
defined, the early-stop rule, resume, the JSON fields and clear errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments import atlas as A
from experiments.cli import main

SEED = 2001
BASE = dict(system="unicycle", n=2, seed=SEED, env="kinematic", t_final=10.0,
            run_timeout=60.0)
TINY = A.AtlasConfig(controllers=("guiding", "polar"), families=("delay",),
                     magnitudes=(0.0, 1.0, 2.0), **BASE)


def _csv(out: Path) -> list[dict]:
    return A.read_atlas(out)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas") / "tiny"
    return out, A.atlas(TINY, out, workers=2, progress=False)


def test_every_controller_sees_the_same_draw_for_a_run_index(tiny):
    out, result = tiny
    rows = _csv(out)
    worlds: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        worlds.setdefault((r["family"], r["magnitude"], r["index"]), {})[r["controller"]] = r
    assert len(worlds) == 3 * 2
    for key, by in worlds.items():
        assert set(by) == {"guiding", "polar"}, key
        a, b = by["guiding"], by["polar"]
        assert a["perturbation"] == b["perturbation"] and a["x0"] == b["x0"], key
    # and the draw grows with the magnitude (delay periods = 2 m u for the same variate u)
    d = {m: worlds[("delay", m, 1)]["polar"]["perturbation"]["delay_periods"]
         for m in (1.0, 2.0)}
    assert d[2.0] == pytest.approx(2.0 * d[1.0])
    # magnitude 0 is the nominal world, one cell per controller shared by every curve
    assert worlds[(A.NOMINAL, 0.0, 1)]["polar"]["perturbation"]["family"] == "none"


def test_one_csv_row_per_run_and_success_is_the_pose_criterion(tiny):
    out, result = tiny
    rows = _csv(out)
    run = [c for c in result.cells if not c.stopped]
    assert len(rows) == sum(c.n for c in run) == len(run) * TINY.n
    assert (out / A.TABLE).read_text().splitlines()[0] == ",".join(A.ATLAS_COLUMNS)
    for r in rows:
        assert r["success"] == (r["parked"] is True)
        if r["success"]:
            assert r["position_error"] <= 0.02 * 2 ** 0.5 and r["max_angle_error_deg"] <= 1.0
    for c in run:
        mine = [r for r in rows if (r["controller"], r["family"], r["magnitude"])
                == (c.controller, A.cell_family(c.family, c.magnitude), c.magnitude)]
        assert c.successes == sum(r["success"] for r in mine)
        assert c.converged == sum(r["status"] == "converged" for r in mine)
    text = (out / A.LEADERBOARD).read_text()
    assert "modulo 2π" in text and "Wilson" in text
    assert {p.name for p in result.plots} == {"delay.png", "margins.png"}
    assert all(p.stat().st_size > 0 for p in result.plots)


def _rows(successes: int, n: int) -> list[dict]:
    return [{"status": "converged" if i < successes else "timeout", "parked": i < successes,
             "progress": None if i < successes else "stalled", "final_error": 0.01 * (i + 1),
             "t_converged": 5.0 + i if i < successes else None} for i in range(n)]


def test_the_nominal_cell_is_run_once_and_shared_by_every_family(tmp_path):
    """Two families on one grid: their magnitude-0 cells are the one nominal sweep (its runs
    once in atlas.csv), and each family's curve starts from its success rate."""
    cfg = A.AtlasConfig(controllers=("guiding",), families=("delay", "noise"),
                        magnitudes=(0.0, 1.0), **BASE)
    result = A.atlas(cfg, tmp_path / "a", progress=False, plots=False)
    cells = tmp_path / "a" / "cells" / "guiding"
    assert sorted(p.name for p in cells.iterdir()) == ["delay", "noise", "none"]
    assert not (cells / "delay" / "m0").exists() and (cells / "none" / "m0").is_dir()
    assert result.ran == 3 * cfg.n
    rows = _csv(tmp_path / "a")
    assert len(rows) == 3 * cfg.n
    assert sum(r["family"] == "none" for r in rows) == cfg.n
    by = {(c.family, c.magnitude): c for c in result.cells}
    assert by[("delay", 0.0)].successes == by[("noise", 0.0)].successes == cfg.n


def test_magnitude_zero_of_every_family_is_the_nominal_world_on_physics():
    """The premise of the shared nominal cell: on MuJoCo, run 0 of every family at magnitude
    0 ends where the unperturbed run ends (the same state to round-off: a scale of 1 or a
    delay of 0 may take another path through the arithmetic)."""
    from experiments import perturbations as P
    from experiments.sweep_run import SweepConfig, run_one

    ends = {}
    for family in P.families_for("mujoco"):
        cfg = SweepConfig(system="unicycle", controller="interception", family=family, n=1,
                          seed=SEED, magnitude=0.0, env="mujoco", t_final=3.0)
        row = run_one(cfg, 0)
        assert row["status"] not in ("error", "wall_timeout"), (family, row["reason"])
        ends[family] = row["final_state"]
    assert len(ends) > 10
    for family, x in ends.items():
        assert x == pytest.approx(ends[A.NOMINAL], abs=1e-9), family


def test_margin_and_score_on_a_constructed_table():
    grid = (0.0, 0.5, 1.0, 1.5)
    table = {  # successes out of 10 per magnitude
        "a": (10, 9, 8, 10),   # 0.8 < 0.9 at m = 1: margin 0.5 even though 1.5 recovers
        "b": (10, 10, 10, 9),  # every cell >= 0.9: margin 1.5
        "c": (8, 10, 10, 10),  # fails at once: no margin
    }
    cells = [A.cell_summary(c, "noise", m, _rows(k, 10))
             for c, ks in table.items() for m, k in zip(grid, ks)]
    got = {s.controller: s for s in A.scores(cells)}
    assert got["a"].margin == 0.5 and got["b"].margin == 1.5 and got["c"].margin is None
    assert got["a"].score == pytest.approx((1.0 + 0.9 + 0.8 + 1.0) / 4)
    assert got["b"].score == pytest.approx(0.975)
    c0 = cells[0]
    assert (c0.ci_low, c0.ci_high) == pytest.approx((0.7225, 1.0), abs=1e-4)  # Wilson, 10/10
    a1 = cells[1]
    assert a1.median_final_error == pytest.approx(0.055)
    assert a1.median_t_converged == pytest.approx(9.0)
    assert a1.timeouts == {"stalled": 1}
    # a stopped cell has no rate, fails the margin and counts 0 in the score
    stopped = [A.cell_summary("d", "noise", 0.0, _rows(10, 10)),
               A.cell_summary("d", "noise", 0.5, _rows(0, 10)),
               A.cell_summary("d", "noise", 1.0, _rows(0, 10)),
               A.cell_summary("d", "noise", 1.5, None)]
    (s,) = A.scores(stopped)
    assert s.margin == 0.0 and s.score == pytest.approx(0.25) and s.stopped_at == 1.5


def test_the_early_stop_rule():
    assert A.stop_index([1.0, 0.05, 0.0]) == 3
    assert A.stop_index([0.05, 0.5, 0.05]) is None  # not consecutive
    assert A.stop_index([0.0, 0.0]) == 2
    assert A.stop_index([0.1, 0.1, 0.1]) is None  # 10 % is not below 10 %
    assert A.stop_index([]) is None


def test_a_curve_stops_after_two_magnitudes_below_ten_percent(tmp_path):
    """The sampled guiding strategy on the ideal model fails under max sensor noise (its Step
    1 does not reach the impasse set); the curve stops after two such magnitudes."""
    cfg = A.AtlasConfig(controllers=("guiding",), families=("noise",),
                        magnitudes=(0.0, 1.0, 1.5, 2.0), **BASE)
    result = A.atlas(cfg, tmp_path / "a", progress=False, plots=False)
    by = {c.magnitude: c for c in result.cells}
    assert by[0.0].success_rate == 1.0
    assert by[1.0].success_rate < A.STOP_RATE and by[1.5].success_rate < A.STOP_RATE
    assert by[2.0].stopped and by[2.0].n == 0
    assert not (tmp_path / "a" / "cells" / "guiding" / "noise" / "m2").exists()
    assert "stopped" in (tmp_path / "a" / A.LEADERBOARD).read_text()
    (s,) = result.scores
    assert s.margin == 0.0 and s.stopped_at == 2.0


def test_resume_completes_a_killed_atlas_to_the_same_table(tiny, tmp_path):
    import shutil

    ref_out, ref = tiny
    out = tmp_path / "again"
    shutil.copytree(ref_out, out)
    (out / A.TABLE).unlink()
    cut = out / "cells" / "polar" / "delay" / "m1" / "results.csv"
    lines = cut.read_text().splitlines(keepends=True)
    cut.write_text("".join(lines[:-1]))  # the last run of a cell lost
    shutil.rmtree(out / "cells" / "polar" / "delay" / "m2")  # a cell not started
    with pytest.raises(A.AtlasError, match="--resume"):
        A.atlas(TINY, out, progress=False, plots=False)
    again = A.atlas(TINY, out, resume=True, progress=False, plots=False)
    assert again.ran == 1 + TINY.n
    strip = [{k: v for k, v in r.items() if k != "recording"} for r in _csv(out)]
    assert strip == [{k: v for k, v in r.items() if k != "recording"} for r in _csv(ref_out)]
    other = A.AtlasConfig(**{**TINY.to_dict(), "seed": SEED + 1,
                             "controllers": TINY.controllers, "families": TINY.families,
                             "magnitudes": TINY.magnitudes})
    with pytest.raises(A.AtlasError, match="different settings: seed"):
        A.atlas(other, out, resume=True, progress=False, plots=False)


def _args(out: Path, *extra: str) -> list[str]:
    return ["atlas", "--system", "unicycle", "--env", "kinematic", "--n", "1", "--seed",
            str(SEED), "--t-final", "10", "--out", str(out), "--quiet", *extra]


def test_json_has_cells_and_scores(tmp_path, capsys):
    code = main(_args(tmp_path / "j", "--controllers", "polar", "--families", "delay",
                      "--magnitudes", "0,1", "--json"))
    assert code == 0
    obj = json.loads(capsys.readouterr().out)
    assert [(c["controller"], c["family"], c["magnitude"]) for c in obj["cells"]] == [
        ("polar", "delay", 0.0), ("polar", "delay", 1.0)]
    for c in obj["cells"]:
        assert {"controller", "family", "magnitude", "n", "converged", "success_rate",
                "ci_low", "ci_high", "median_final_error", "median_t_converged"} <= set(c)
        assert c["n"] == 1 and c["ci_low"] <= c["success_rate"] <= c["ci_high"]
    (s,) = obj["scores"]
    assert set(s) >= {"controller", "family", "margin", "score"}
    assert "modulo 2π" in obj["criterion"]


@pytest.mark.parametrize("extra, message", [
    (("--families", "snow"), "unknown family 'snow' on kinematic; valid: none, actuator"),
    (("--families", "friction"), "unknown family 'friction' on kinematic; valid: none"),
    (("--controllers", "magic"), "unknown controller 'magic' for 'unicycle' on kinematic; "
                                 "valid: guiding"),
    (("--magnitudes", "0,-1"), "finite number >= 0"),
    (("--magnitudes", "0,nan"), "finite number >= 0"),
    (("--magnitudes", "0,inf"), "finite number >= 0"),
    (("--magnitudes", "0,x"), "not a number"),
    (("--families", "delay", "--magnitudes", "0,6"),
     "beyond the physical limit of family 'delay': valid 0 <= magnitude <= 5"),
    (("--magnitudes", ","), "the magnitude grid is empty"),
    (("--magnitudes", "1,0.5"), "distinct and increasing"),
    (("--controllers", ","), "empty list"),
    (("--workers", "0"), "workers must be a positive integer"),
    (("--address", "localhost:1"), "--address is for the ray backend"),
])
def test_bad_input_is_one_clear_line_and_exit_2(tmp_path, capsys, extra, message):
    assert main(_args(tmp_path / "bad", *extra)) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("nhpark: error: ")
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
@pytest.mark.ray
def test_ray_backend_gives_the_same_table_as_the_local_one(tiny, tmp_path):
    import signal

    pytest.importorskip("ray")
    ref_out, _ = tiny
    out = tmp_path / "ray"
    before = signal.getsignal(signal.SIGTERM)
    A.atlas(TINY, out, workers=2, backend="ray", progress=False, plots=False)
    assert A.read_atlas(out) == A.read_atlas(ref_out)
    assert signal.getsignal(signal.SIGTERM) == before  # Ray's handler does not stay


def test_the_documented_magnitude_table_is_the_code():
    """docs/robustness/atlas.md states the ranges at the grid magnitudes and the limits."""
    import math
    import re

    from experiments import perturbations as P

    doc = (Path(__file__).resolve().parents[2] / "docs" / "robustness" / "atlas.md").read_text()
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| (\w+) \(.*$", doc, re.M)}
    assert set(P.RANGES) <= set(rows)
    for family, row in rows.items():
        if family == "all":
            continue
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[-1].startswith(f"{P.MAGNITUDE_LIMITS[family]:g}:"), family
        for m, cell in zip(A.DEFAULT_MAGNITUDES + (P.MAGNITUDE_LIMITS[family],), cells[1:]):
            r = P.ranges_at(family, m)
            if "scale" in r:
                want = [r["scale"][0], r["scale"][1]]
            elif family in ("mass", "wheel_radius"):
                want = [100 * r["relative"]]
            elif family == "actuator":
                want = [100 * r["gain"], 1000 * r["lag"]]
            elif family == "delay":
                want = [r["periods"], 10 * r["periods"]]
            elif family == "steering":  # the bounds the draw stays above [rad/s, N m]
                want = [1 / r["slew_time"], 1 / r["weakness"]] if r["slew_time"] else []
            elif family == "sensing":  # [cm, deg, s, s, mrad/s]
                want = [100 * r["fix_sigma"], math.degrees(r["heading_sigma"]), r["fix_period"],
                        r["fix_latency"], 1000 * r["gyro_bias"]]
            elif family == "slope":
                want = [r["angle"]]
            elif family == "rough":
                want = [1000 * r["rms"]]
            elif family == "ice":
                want = [r["friction"]]
            elif family == "push":
                want = [r["dv"]]
            else:  # noise [mm, deg], initial [cm, deg]
                scale = 1000 if family == "noise" else 100
                want = [scale * r["position"], math.degrees(r["angle"])]
            got = [float(v) for v in re.findall(r"\d+(?:\.\d+)?", cell.split(":")[-1])]
            nonzero = [v for v in got if v != 0.0]  # "0…" lower ends of one-sided ranges
            assert nonzero == pytest.approx([w for w in want if w != 0.0], rel=2e-3), (
                family, m, cell)
