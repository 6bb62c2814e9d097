"""`nhpark sweep`: one row per run, written as runs finish; a killed sweep resumes to exactly
n distinct rows; the same seed gives the same table for any number of workers and on Ray;
failing, crashing and overrunning runs become rows."""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from envs.trajectory import STATUSES
from experiments import perturbations as P
from experiments import sweep as S

ACCEPTANCE = ["--system", "unicycle", "--controller", "guiding", "--perturb", "friction",
              "--env", "mujoco", "--n", "20", "--seed", "7"]
CONFIG = S.SweepConfig(system="unicycle", controller="guiding", family="friction", n=20,
                       seed=7, env="mujoco")


def _cli(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "experiments.sweep", *args, "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kwargs)


def _data_lines(out: Path) -> list[str]:
    path = out / S.RESULTS
    if not path.exists():
        return []
    return [ln for ln in path.read_text().splitlines()[1:] if ln]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The acceptance sweep, run to completion by the CLI with two workers."""
    out = tmp_path_factory.mktemp("sweep") / "reference"
    proc = _cli(*ACCEPTANCE, "--workers", "2", "--out", str(out))
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert "20/20 runs" in stdout
    return out


@pytest.mark.slow
def test_acceptance_sweep_has_twenty_rows_with_their_exact_perturbations(reference):
    rows = S.read_table(reference)
    assert [r["index"] for r in rows] == list(range(20))
    assert len(_data_lines(reference)) == 20
    base = CONFIG.scenario()
    for r in rows:
        assert r["status"] in STATUSES
        assert r["reason"]
        expected = P.sample("friction", "moderate", base, P.run_seed(7, r["index"])).record
        assert r["perturbation"] == expected
        assert 0.6 <= r["perturbation"]["friction_scale"] <= 1.2
        assert r["x0"] == [0.0, 0.0, 0.5]
        assert len(r["final_state"]) == 3 and r["n_samples"] > 0
        # The table's derived errors agree with its final state.
        th, x, y = r["final_state"]
        assert r["position_error"] == pytest.approx((x * x + y * y) ** 0.5)
        assert r["parked"] == (abs(x) <= 0.02 and abs(y) <= 0.02 and abs(th) <= 0.017453292519943295)
    assert len({r["perturbation"]["friction_scale"] for r in rows}) == 20
    timing = (reference / S.TIMING).read_text().splitlines()
    assert timing[0] == "index,wall_time,cpu_time,backend,workers" and len(timing) == 21


@pytest.mark.slow
def test_killed_sweep_resumes_to_exactly_the_reference_rows(tmp_path, reference):
    out = tmp_path / "killed"
    proc = _cli(*ACCEPTANCE, "--workers", "2", "--out", str(out), start_new_session=True)
    deadline = time.monotonic() + 300
    while len(_data_lines(out)) < 3:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, without warning
    proc.communicate(timeout=60)
    done = len(_data_lines(out))
    assert 3 <= done < 20
    resumed = _cli(*ACCEPTANCE, "--workers", "2", "--out", str(out), "--resume")
    stdout, stderr = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, stderr
    lines = _data_lines(out)
    assert len(lines) == 20
    assert sorted(int(ln.split(",", 1)[0]) for ln in lines) == list(range(20))
    assert S.read_table(out) == S.read_table(reference)
    assert f"({20 - done} new" in stdout


@pytest.mark.slow
def test_same_seed_one_worker_in_process_gives_the_identical_table(tmp_path, reference):
    summary = S.sweep(CONFIG, tmp_path / "again", workers=1, progress=False)
    assert summary.ran == 20 and summary.done_before == 0
    assert S.read_table(tmp_path / "again") == S.read_table(reference)
    # Byte for byte, once sorted (rows land in completion order).
    assert sorted((tmp_path / "again" / S.RESULTS).read_text().splitlines()) == \
        sorted((reference / S.RESULTS).read_text().splitlines())


@pytest.mark.slow
def test_a_row_cut_short_by_a_kill_is_dropped_and_redone(tmp_path, reference):
    out = tmp_path / "cut"
    shutil.copytree(reference, out)
    text = (out / S.RESULTS).read_text().splitlines(keepends=True)
    (out / S.RESULTS).write_text("".join(text[:18]) + text[18][: len(text[18]) // 2])
    summary = S.sweep(CONFIG, out, workers=2, resume=True, progress=False)
    assert summary.done_before == 17 and summary.ran == 3
    assert len(_data_lines(out)) == 20
    assert S.read_table(out) == S.read_table(reference)
    again = S.sweep(CONFIG, out, workers=2, resume=True, progress=False)
    assert again.ran == 0 and len(_data_lines(out)) == 20


SHORT = S.SweepConfig(system="unicycle", controller="polar", family="friction", n=5, seed=3,
                      env="mujoco", t_final=2.0)


def test_crashing_and_raising_runs_become_rows_and_the_sweep_goes_on(tmp_path, monkeypatch):
    """Run 1's worker dies (os._exit in the simulator build), run 3 raises: both are rows,
    the other runs are as usual."""
    if threading.active_count() != 1:
        pytest.skip("needs the fork start method (a single-threaded test process) so that "
                    "the workers inherit the patched envs.make")
    import envs

    base = SHORT.scenario()
    crash = P.sample("friction", "moderate", base, P.run_seed(3, 1)).record["friction_scale"]
    boom = P.sample("friction", "moderate", base, P.run_seed(3, 3)).record["friction_scale"]
    real_make = envs.make

    def make(system, backend="kinematic", **options):
        if options.get("friction_scale") == crash:
            os._exit(3)
        if options.get("friction_scale") == boom:
            raise RuntimeError("boom")
        return real_make(system, backend, **options)

    monkeypatch.setattr(envs, "make", make)
    S.sweep(SHORT, tmp_path, workers=2, progress=False)
    rows = S.read_table(tmp_path)
    assert [r["index"] for r in rows] == [0, 1, 2, 3, 4]
    assert rows[1]["status"] == S.CRASHED and "died" in rows[1]["reason"]
    assert rows[3]["status"] == S.ERROR and rows[3]["reason"].startswith("RuntimeError: boom")
    assert rows[3]["perturbation"]["friction_scale"] == boom
    for k in (0, 2, 4):
        assert rows[k]["status"] in STATUSES and rows[k]["n_samples"] > 0


def test_sweeps_sharing_a_pool_give_their_own_tables_and_survive_a_dying_worker(
        tmp_path, monkeypatch):
    """An atlas runs its cells on one ``LocalPool``: each sweep's table is the one it gets
    alone, and a worker that dies in one sweep is replaced for the next."""
    if threading.active_count() != 1:
        pytest.skip("needs the fork start method (a single-threaded test process) so that "
                    "the workers inherit the patched envs.make")
    import dataclasses

    import envs
    from experiments.sweep_executors import LocalPool

    other = dataclasses.replace(SHORT, seed=4)
    S.sweep(SHORT, tmp_path / "alone", workers=2, progress=False)
    S.sweep(other, tmp_path / "other-alone", workers=2, progress=False)
    base = SHORT.scenario()
    crash = P.sample("friction", "moderate", base, P.run_seed(3, 2)).record["friction_scale"]
    real_make = envs.make

    def make(system, backend="kinematic", **options):
        if options.get("friction_scale") == crash:
            os._exit(3)
        return real_make(system, backend, **options)

    monkeypatch.setattr(envs, "make", make)
    with LocalPool(2) as pool:
        S.sweep(SHORT, tmp_path / "first", workers=2, progress=False, pool=pool)
        S.sweep(other, tmp_path / "second", workers=2, progress=False, pool=pool)
    first = S.read_table(tmp_path / "first")
    assert first[2]["status"] == S.CRASHED
    assert [r for r in first if r["index"] != 2] == [
        r for r in S.read_table(tmp_path / "alone") if r["index"] != 2]
    assert S.read_table(tmp_path / "second") == S.read_table(tmp_path / "other-alone")


def test_a_run_over_its_wall_clock_budget_is_a_wall_timeout_row(tmp_path):
    cfg = S.SweepConfig(system="unicycle", controller="polar", family="none", n=2, seed=0,
                        env="mujoco", t_final=30.0, run_timeout=0.05)
    S.sweep(cfg, tmp_path, workers=2, progress=False)
    rows = S.read_table(tmp_path)
    assert [r["status"] for r in rows] == [S.WALL_TIMEOUT] * 2
    assert "0.05 s" in rows[0]["reason"]


def test_bad_input_and_resume_mismatch_are_clear_errors(tmp_path):
    with pytest.raises(S.SweepError, match="valid: none, friction"):
        S.sweep(S.SweepConfig("unicycle", "polar", "hail", 2, 0), tmp_path / "a", progress=False)
    with pytest.raises(S.SweepError, match="actuator, delay, noise"):
        S.sweep(S.SweepConfig("unicycle", "polar", "mass", 2, 0, env="kinematic"),
                tmp_path / "a", progress=False)
    with pytest.raises(S.SweepError, match=r"unknown parameter\(s\) bogus .*valid: control_timestep, gamma"):
        S.sweep(S.SweepConfig("unicycle", "polar", "none", 2, 0, params={"bogus": 1}),
                tmp_path / "a", progress=False)
    cfg = S.SweepConfig("unicycle", "polar", "none", 1, 0, t_final=1.0)
    S.sweep(cfg, tmp_path / "b", progress=False)
    with pytest.raises(S.SweepError, match="--resume"):
        S.sweep(cfg, tmp_path / "b", progress=False)
    with pytest.raises(S.SweepError, match="seed = 0 \\(now 1\\)"):
        S.sweep(S.SweepConfig("unicycle", "polar", "none", 1, 1, t_final=1.0), tmp_path / "b",
                resume=True, progress=False)
    grown = S.sweep(S.SweepConfig("unicycle", "polar", "none", 2, 0, t_final=1.0),
                    tmp_path / "b", resume=True, progress=False)
    assert grown.done_before == 1 and grown.ran == 1
    assert S.read_manifest(tmp_path / "b").n == 2


def test_cli_parser_registers_sweep_and_reports_bad_input(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="nhpark")
    sub = parser.add_subparsers(dest="command")
    S.add_sweep_parser(sub)
    args = parser.parse_args(["sweep", "--system", "unicycle", "--controller", "polar",
                              "--perturb", "snow", "--n", "2", "--seed", "1",
                              "--out", str(tmp_path / "x"), "--quiet"])
    assert args.func is S.cmd_sweep
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhpark: error: unknown perturbation family 'snow'")
    assert "friction, wheel_friction, mass" in err


@pytest.mark.slow
@pytest.mark.ray
def test_ray_backend_gives_the_same_table_as_the_local_one(tmp_path, reference):
    pytest.importorskip("ray", reason="the ray backend needs the 'ray' extra "
                                      "(pip install 'nhpark[ray]')")
    summary = S.sweep(CONFIG, tmp_path / "ray", workers=2, backend="ray", progress=False)
    assert summary.ran == 20
    assert S.read_table(tmp_path / "ray") == S.read_table(reference)


def test_record_failures_writes_a_recording_only_for_runs_that_did_not_converge(tmp_path):
    """The polar law parks the parallel start in about 8 s on MuJoCo: with 10 s it converges
    (no recording), with 2 s it times out (recorded)."""
    for t_final, expect_file in ((10.0, False), (2.0, True)):
        out = tmp_path / f"t{t_final:g}"
        cfg = S.SweepConfig(system="unicycle", controller="polar", family="none", n=1, seed=0,
                            case="parallel", t_final=t_final, record="failures")
        S.sweep(cfg, out, progress=False)
        (row,) = S.read_table(out)
        assert (row["status"] == "converged") != expect_file
        if expect_file:
            assert row["recording"] == "runs/run_00000.rrd"
            assert (out / row["recording"]).stat().st_size > 10_000
        else:
            assert row["recording"] is None and not (out / "runs").exists()


def test_a_manifest_with_the_older_name_of_the_control_tick_reads_back():
    cfg = S.SweepConfig(system="unicycle", controller="guiding", family="none", n=2, seed=1)
    old = {**cfg.to_dict(), "control_period": 0.02}
    del old["control_timestep"]
    assert S.SweepConfig.from_dict(old).control_timestep == 0.02
    assert S.SweepConfig.from_dict(cfg.to_dict()) == cfg


def test_magnitude_sweep_rows_carry_it_and_the_cli_takes_one_level(tmp_path, capsys):
    cfg = S.SweepConfig("unicycle", "polar", "delay", 2, 2003, env="kinematic", t_final=1.0,
                        magnitude=1.5)
    S.sweep(cfg, tmp_path / "m", progress=False)
    rows = S.read_table(tmp_path / "m")
    assert [(r["magnitude"], r["strength"]) for r in rows] == [(1.5, None)] * 2
    assert all(0.0 <= r["perturbation"]["delay_periods"] <= 3.0 for r in rows)
    assert all(r["perturbation"]["magnitude"] == 1.5 for r in rows)
    parser = argparse.ArgumentParser(prog="nhpark")
    S.add_sweep_parser(parser.add_subparsers(dest="command"))
    base = ["sweep", "--system", "unicycle", "--controller", "polar", "--perturb", "delay",
            "--env", "kinematic", "--n", "1", "--seed", "1", "--quiet"]
    for extra, message in ((["--magnitude", "9"], "beyond the physical limit of family "
                                                  "'delay': valid 0 <= magnitude <= 5"),
                           (["--magnitude", "-1"], "finite number >= 0"),
                           (["--magnitude", "1", "--strength", "max"], "not both")):
        args = parser.parse_args([*base, "--out", str(tmp_path / "x"), *extra])
        assert args.func(args) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_table_written_before_the_magnitude_and_progress_columns_reads_and_resumes(tmp_path):
    from experiments.sweep_table import LEGACY_COLUMNS

    cfg = S.SweepConfig("unicycle", "polar", "none", 2, 0, env="kinematic", t_final=1.0)
    S.sweep(S.SweepConfig(**{**cfg.to_dict(), "n": 1}), tmp_path, progress=False)
    table = tmp_path / S.RESULTS
    import csv
    import io

    header, line = table.read_text().splitlines()
    (cells,) = csv.reader([line])
    assert cells[-1] == "stalled"  # a 1 s horizon: a timeout that was no longer improving
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells[:len(LEGACY_COLUMNS)])
    table.write_text(",".join(LEGACY_COLUMNS) + "\n" + buf.getvalue())
    (old,) = S.read_table(tmp_path)
    assert old["magnitude"] is None and old["progress"] is None and old["index"] == 0
    S.sweep(cfg, tmp_path, resume=True, progress=False)
    assert table.read_text().splitlines()[0] == ",".join(S.COLUMNS)
    rows = S.read_table(tmp_path)
    assert [r["index"] for r in rows] == [0, 1] and rows[0] == old


def test_timeout_rows_tell_progressing_from_stalled():
    import numpy as np

    from envs import systems
    from envs.trajectory import Trajectory
    from experiments.sweep_run import PROGRESSING, STALLED, timeout_progress

    system = systems.get("unicycle")  # (theta, x, y)

    def traj(err):
        t = np.linspace(0.0, 10.0, len(err))
        x = np.column_stack([np.zeros(len(err)), err, np.zeros(len(err))])
        return Trajectory("unicycle", "kinematic", t, x, np.zeros((len(err), 2)),
                          ["1"] * len(err), {}, {}, "timeout", "")

    slow = traj(np.exp(-0.1 * np.linspace(0.0, 10.0, 101)))  # 22 % down over 2.5 s
    assert timeout_progress(slow, system) == PROGRESSING
    stuck = traj(np.r_[np.linspace(1.0, 0.3, 60), np.full(41, 0.3)])
    assert timeout_progress(stuck, system) == STALLED
    # a heading that turned a full circle is no error: stuck at 2 pi is stalled, not far off
    x = np.column_stack([np.linspace(0.0, 2 * np.pi, 101), np.zeros(101), np.zeros(101)])
    circle = Trajectory("unicycle", "kinematic", np.linspace(0, 10, 101), x,
                        np.zeros((101, 2)), ["1"] * 101, {}, {}, "timeout", "")
    assert timeout_progress(circle, system) == PROGRESSING


def test_parked_judges_headings_modulo_two_pi():
    import math

    from envs import systems
    from experiments.sweep_run import spec_errors

    system = systems.get("unicycle")
    parked, pos, heading, max_angle = spec_errors(system, [2 * math.pi + 0.01, 0.005, -0.01])
    assert parked is True and heading == pytest.approx(math.degrees(0.01))
    assert spec_errors(system, [math.pi, 0.0, 0.0])[0] is False


def test_a_physics_sweep_stops_its_runs_inside_the_parking_box():
    """On MuJoCo a sweep's default rollout tolerance is the largest ball inside the parking
    box (2 cm, 1 deg: radius 1 deg in radians), so that ``converged`` implies ``parked``; the
    ideal model keeps its own tolerance, and a given ``tol`` is kept."""
    import math

    from experiments.sweep import SweepConfig

    physics = SweepConfig(system="fwd_car", controller="guiding-parallel", family="none",
                          n=1, seed=0, case="parallel")
    assert physics.scenario().tol == pytest.approx(math.radians(1.0), rel=1e-12)
    ideal = SweepConfig(system="fwd_car", controller="guiding-parallel", family="none",
                        n=1, seed=0, case="parallel", env="kinematic")
    assert ideal.scenario().tol == 1e-6
    given = SweepConfig(system="fwd_car", controller="guiding-parallel", family="none",
                        n=1, seed=0, case="parallel", tol=0.02)
    assert given.scenario().tol == 0.02


def test_sweep_params_parse_as_for_run_and_a_list_resumes(tmp_path):
    """``--param`` of a sweep is ``nhpark run``'s (one value per input as ``0.4,1``); the
    list is stored as sweep.json's JSON list, so resuming with the same flags is the same
    sweep."""
    import json

    from experiments import cli

    argv = ["sweep", "--system", "trailer_robot", "--controller", "guiding", "--perturb",
            "none", "--seed", "0", "--env", "kinematic", "--t-final", "0.5", "--param",
            "bounds=0.4,1", "--out", str(tmp_path), "--quiet"]
    assert cli.main([*argv, "--n", "1"]) == 0
    assert json.loads((tmp_path / "sweep.json").read_text())["config"]["params"] == {
        "bounds": [0.4, 1]}
    assert cli.main([*argv, "--n", "2", "--resume"]) == 0
    assert cli.main([*argv[:-4], "--param", "alpha", "--out", str(tmp_path / "b"), "--n",
                     "1"]) == 2
