"""Faults a run or a sweep must survive: kills, a full disk, a second sweep on the same
directory, damaged tables, a broken viewer, an unexpected exception, an endless run.

Every test here is one fault counted in ``docs/reliability.md``
(``tests/faults/reliability_doc.py``).
"""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from envs.trajectory import TrajectoryBuilder
from experiments import cli
from experiments import sweep as S
from experiments.sweep_lock import SweepLock

QUICK_SWEEP = ["--system", "unicycle", "--controller", "guiding", "--perturb", "none",
               "--env", "kinematic", "--n", "4", "--seed", "2000", "--t-final", "1"]
# runs of about a third of a second each: slow enough to be killed half way
SLOW_SWEEP = ["--system", "unicycle", "--controller", "time-varying", "--perturb", "initial",
              "--env", "kinematic", "--n", "12", "--seed", "2000", "--t-final", "20"]


def _nhpark(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "experiments.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kwargs)


def _data_lines(out: Path) -> list[str]:
    path = out / S.RESULTS
    return [ln for ln in path.read_text().splitlines()[1:] if ln] if path.exists() else []


def _no_traceback(*texts: str) -> None:
    for text in texts:
        assert "Traceback" not in text, text


def test_full_disk_during_a_recorded_run_keeps_the_summary(tmp_path):
    """The recording goes to a file on which every write fails with ENOSPC (``/dev/full``):
    the run's summary is printed, marked as a failed recording, and the exit is non-zero."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    target = tmp_path / "full.rrd"
    target.symlink_to("/dev/full")
    proc = _nhpark("run", "--system", "unicycle", "--t-final", "1", "--record", str(target),
                   "--json")
    out, err = proc.communicate(timeout=120)
    _no_traceback(out, err)
    assert proc.returncode == 1, err
    import json

    summary = json.loads(out)
    assert summary["status"] == "timeout" and summary["n_samples"] > 10
    assert summary["recording"] is None
    assert "No space left on device" in summary["recording_error"]
    assert "recording" in [ln for ln in err.splitlines() if ln.startswith("nhpark: ")][0]


@pytest.mark.slow
def test_killed_sweep_resumes_to_exactly_a_fresh_sweep(tmp_path):
    fresh = tmp_path / "fresh"
    proc = _nhpark("sweep", *SLOW_SWEEP, "--out", str(fresh), "--quiet")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    killed = tmp_path / "killed"
    proc = _nhpark("sweep", *SLOW_SWEEP, "--out", str(killed), "--quiet",
                   start_new_session=True)
    deadline = time.monotonic() + 120
    while len(_data_lines(killed)) < 3:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    done = len(_data_lines(killed))
    assert 3 <= done < 12
    proc = _nhpark("sweep", *SLOW_SWEEP, "--out", str(killed), "--quiet", "--resume")
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    _no_traceback(out, err)
    assert S.read_table(killed) == S.read_table(fresh)
    indices = [int(ln.split(",", 1)[0]) for ln in _data_lines(killed)]
    assert sorted(indices) == list(range(12))
    timing = [ln.split(",", 1)[0] for ln in (killed / S.TIMING).read_text().splitlines()[1:]]
    assert len(timing) == len(set(timing)) == 12


def test_a_second_sweep_on_a_locked_directory_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "shared"
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(out), "--quiet"]) == 0
    before = (out / S.RESULTS).read_text()
    with SweepLock(out):  # this process holds it, as a running sweep would
        proc = _nhpark("sweep", *QUICK_SWEEP, "--out", str(out), "--quiet", "--resume",
                       "--n", "6")
        out_text, err = proc.communicate(timeout=120)
    _no_traceback(out_text, err)
    assert proc.returncode == 2
    assert f"in use by another sweep (pid {os.getpid()})" in err
    assert (out / S.RESULTS).read_text() == before  # nothing run twice, nothing written
    # released: the resume goes through
    assert cli.main(["sweep", *QUICK_SWEEP[:-6], "--n", "6", *QUICK_SWEEP[-4:], "--out",
                     str(out), "--quiet", "--resume"]) == 0
    assert [r["index"] for r in S.read_table(out)] == list(range(6))


@pytest.mark.slow
def test_two_concurrent_sweeps_on_one_directory_run_no_row_twice(tmp_path):
    """A sweep running in one process, a resume of it started in another: the second is
    refused naming the first's pid; the first finishes with every index once."""
    out = tmp_path / "shared"
    # 60 runs of about 0.2 s: the first sweep is still running when the second has started
    # (a Python process takes a second or two to import the project)
    long_sweep = [*SLOW_SWEEP[:SLOW_SWEEP.index("--n") + 1], "60",
                  *SLOW_SWEEP[SLOW_SWEEP.index("--n") + 2:]]
    first = _nhpark("sweep", *long_sweep, "--out", str(out), "--quiet")
    deadline = time.monotonic() + 120
    while not _data_lines(out):
        assert first.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    second = _nhpark("sweep", *long_sweep, "--out", str(out), "--quiet", "--resume")
    out2, err2 = second.communicate(timeout=120)
    out1, err1 = first.communicate(timeout=300)
    _no_traceback(out1, err1, out2, err2)
    assert first.returncode == 0, err1
    assert second.returncode == 2
    assert f"in use by another sweep (pid {first.pid})" in err2
    indices = [int(ln.split(",", 1)[0]) for ln in _data_lines(out)]
    assert sorted(indices) == list(range(60))


def _rewrite(path: Path, rows: list[list[str]]) -> None:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    path.write_text(buf.getvalue())


def test_damaged_and_foreign_lines_are_quarantined_on_resume(tmp_path, capsys):
    fresh, out = tmp_path / "fresh", tmp_path / "damaged"
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(fresh), "--quiet"]) == 0
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    rows = list(csv.reader((out / S.RESULTS).read_text().splitlines()))
    header = rows[0]
    # rows are in the order the runs finished: name the runs by the indices they hold
    damaged, kept = rows[1][0], rows[2][0]
    rows[1][header.index("n_switches")] = "many"          # a cell that does not decode
    foreign = list(rows[2])
    foreign[header.index("system")] = "fwd_car"            # a row of another sweep
    rows.append(foreign)
    rows.append(list(rows[3]))                             # an index written twice
    rows.append(["3", "unicycle", "cut"])                  # a line of the wrong length
    _rewrite(out / S.RESULTS, rows)
    with open(out / S.TIMING, "a") as f:
        f.write(f"{kept},0.1,0.1,local,1\nnot,a,timing,line\n")  # a duplicate, a damaged line
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(out), "--quiet", "--resume"]) == 0
    _, err = capsys.readouterr()
    # four table lines; in the timing file the duplicate, the damaged line and the timing
    # of the run whose row was damaged (its run is redone and timed again)
    assert "moved 7 damaged or foreign line(s)" in err, err
    quarantined = list(csv.reader((out / S.QUARANTINE).read_text().splitlines()))
    assert quarantined[0] == ["file", "line", "reason", "content"]
    reasons = " | ".join(r[2] for r in quarantined[1:])
    for why in ("column 'n_switches'", "row of another sweep (system = 'fwd_car')",
                "written before", "3 cells", "timed before", "damaged timing line",
                f"timing of run {damaged}, which has no kept row"):
        assert why in reasons, reasons
    assert S.read_table(out) == S.read_table(fresh)
    timing = [ln.split(",", 1)[0] for ln in (out / S.TIMING).read_text().splitlines()[1:]]
    assert sorted(timing) == ["0", "1", "2", "3"]


def test_a_line_cut_by_a_kill_is_dropped_and_redone(tmp_path):
    fresh, out = tmp_path / "fresh", tmp_path / "cut"
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(fresh), "--quiet"]) == 0
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(out), "--quiet"]) == 0
    text = (out / S.RESULTS).read_text()
    (out / S.RESULTS).write_text(text[: len(text) - 40])   # the last row cut mid-write
    assert cli.main(["sweep", *QUICK_SWEEP, "--out", str(out), "--quiet", "--resume"]) == 0
    assert S.read_table(out) == S.read_table(fresh)


@pytest.mark.slow
def test_sigterm_ends_a_run_with_its_summary_and_status_130(tmp_path):
    proc = _nhpark("run", "--system", "unicycle", "--controller", "time-varying",
                   "--t-final", "1e9")
    for line in proc.stderr:  # the first progress line: the run is under way
        if line.startswith("nhpark: t = "):
            break
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    _no_traceback(out, err)
    assert proc.returncode == 130, err
    assert "status        interrupted" in out
    samples = int(out.split("(")[-1].split(" samples")[0])
    assert samples > 100


@pytest.mark.slow
def test_an_endless_run_shows_progress_and_ends_at_its_wall_budget():
    proc = _nhpark("run", "--system", "unicycle", "--controller", "time-varying",
                   "--env", "kinematic", "--t-final", "1e9", "--max-wall", "4.5")
    out, err = proc.communicate(timeout=120)
    _no_traceback(out, err)
    assert proc.returncode == 0, err
    assert "wall_limit: wall-clock budget of 4.5 s (--max-wall)" in out
    progress = [ln for ln in err.splitlines() if ln.startswith("nhpark: t = ")]
    assert progress, err
    assert "||x - x_set|| = " in progress[0] and "phase pomet" in progress[0]


def test_a_long_run_keeps_a_bounded_number_of_samples_with_its_switches_and_end():
    """Past the budget the builder thins: the count stays within the budget, the first
    sample of every phase (its exact time) and the final state are kept."""
    budget, n = 64, 10_000
    b = TrajectoryBuilder("unicycle", "kinematic", 3, 2, max_samples=budget)
    switches = {0: "a", 1234: "b", 5001: "c", 5002: "d", 9876: "e"}
    phase = "a"
    for k in range(n):
        phase = switches.get(k, phase)
        b.append(0.001 * k, np.array([k, 0.0, 0.0]), np.zeros(2), phase, {"V": float(k)})
        assert len(b) <= budget
    traj = b.finish("timeout", "t_final reached")
    assert budget // 2 <= len(traj) <= budget
    assert traj.x[-1, 0] == n - 1 and traj.t[-1] == pytest.approx(0.001 * (n - 1))
    starts = [(t, to) for t, _, to in traj.phase_changes()]
    assert [to for _, to in starts] == ["b", "c", "d", "e"]
    assert [round(t / 0.001) for t, _ in starts] == [1234, 5001, 5002, 9876]
    assert np.all(np.diff(traj.t) > 0)
    assert traj.meta["sample_stride"] > 1


def test_an_unexpected_exception_is_one_internal_error_line(monkeypatch, capsys):
    from experiments import runner

    def broken(*args, **kwargs):
        raise RuntimeError("injected fault\nsecond line")

    monkeypatch.setattr(runner, "execute", broken)
    argv = ["run", "--system", "unicycle", "--t-final", "0.5"]
    assert cli.main(argv) == 3
    out, err = capsys.readouterr()
    _no_traceback(out, err)
    assert err.strip() == ("nhpark: internal error: RuntimeError: injected fault (command: "
                           "nhpark run --system unicycle --t-final 0.5); rerun with --debug "
                           "for the traceback")
    with pytest.raises(RuntimeError, match="injected fault"):
        cli.main(argv + ["--debug"])


def test_a_broken_vulkan_driver_in_snapshot_is_one_line(tmp_path, monkeypatch, capsys):
    """A driver manifest is present, but the viewer dies when it starts rendering."""
    rrd = tmp_path / "run.rrd"
    assert cli.main(["run", "--system", "unicycle", "--t-final", "0.5", "--record",
                     str(rrd)]) == 0
    from experiments.recording import is_complete

    assert is_complete(rrd)  # a finished run's recording says so
    icd = tmp_path / "broken_icd.json"
    icd.write_text('{"file_format_version": "1.0.0", "ICD": {"library_path": "/nonexistent.so"}}')
    monkeypatch.setenv("VK_ICD_FILENAMES", str(icd))
    from rerun.experimental import ViewerClient

    def spawn(*args, **kwargs):
        raise RuntimeError("vkCreateInstance failed: ERROR_INCOMPATIBLE_DRIVER")

    monkeypatch.setattr(ViewerClient, "spawn", staticmethod(spawn))
    capsys.readouterr()
    assert cli.main(["snapshot", str(rrd), str(tmp_path / "out.png")]) == 2
    out, err = capsys.readouterr()
    _no_traceback(out, err)
    assert "could not start the headless viewer (vkCreateInstance failed" in err
    assert "mesa-vulkan-drivers" in err


def _temporal_entities(path) -> set[str]:
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(str(path)).stream() if not c.is_static}


@pytest.mark.slow
@pytest.mark.parametrize("run", [
    ("--system", "unicycle", "--controller", "time-varying"),
    ("--system", "fwd_car", "--controller", "guiding-parallel", "--env", "mujoco",
     "--tol", "1e-9"),
], ids=["kinematic", "mujoco"])
def test_a_sigkilled_recorded_run_leaves_a_readable_partial_recording(tmp_path, run):
    """The run streams every series: killed without warning 5 s in, its file reads back with
    every sample up to the progress line of 3 s (two flushes before the kill), in order, with
    every channel a finished recording of the same run has (diagnostics, slip, body poses,
    the reference point, the path, the phase log) over the same samples as the states, and
    tells that it is incomplete (no summary, no end event)."""
    from exp_helpers import read_entity, static_entities

    from experiments.recording import is_complete

    path = tmp_path / "killed.rrd"
    proc = _nhpark("run", *run, "--t-final", "1e9", "--record", str(path))
    progress: dict[int, float] = {}
    for line in proc.stderr:
        if line.startswith("nhpark: t = "):
            wall = int(line.split("wall ")[1].split(" s")[0])
            progress[wall] = float(line.split("t = ")[1].split(" s")[0])
            if wall >= 5:
                break
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    t, step, rows = read_entity(path, "/states", "Scalars:scalars")
    assert len(t) > 100
    assert np.all(np.diff(t) > 0) and list(step) == list(range(len(step)))
    first = min(progress)
    assert t[-1] >= progress[first], (t[-1], progress)
    assert t[-1] <= max(progress.values()) + 1.0
    assert np.all(np.isfinite(np.array(rows, dtype=float)))
    assert not is_complete(path)

    finished = tmp_path / "finished.rrd"
    done = _nhpark("run", *run, "--t-final", "0.5", "--record", str(finished), "--quiet")
    done.communicate(timeout=120)
    assert done.returncode == 0 and is_complete(finished)
    temporal = _temporal_entities(finished) - {"/events"}
    assert {"/states", "/inputs", "/guiding", "/phase", "/world/vehicle/chassis",
            "/top/plane/reference_point"} <= temporal
    if "mujoco" in run:
        assert "/slip" in temporal and "/world/vehicle/front_left_wheel" in temporal
    assert _temporal_entities(path) == temporal
    assert static_entities(path) >= static_entities(finished) - {"/summary"}
    assert {"/world/path", "/top/plane/path"} <= static_entities(path)
    for entity, component in [("/inputs", "Scalars:scalars"), ("/guiding", "Scalars:scalars"),
                              ("/slip", "Scalars:scalars"),
                              ("/world/vehicle/chassis", "Transform3D:translation")]:
        if entity in temporal:
            _, steps, values = read_entity(path, entity, component)
            assert list(steps) == list(step), entity  # flushed together with the states
    _, phase_steps, _ = read_entity(path, "/phase", "TextLog:text")
    assert phase_steps[0] == 0


def test_a_long_physics_run_keeps_a_bounded_number_of_samples(monkeypatch):
    """The MuJoCo loop thins its samples the same way: 10 s of unicycle driving (1000 ticks)
    under a budget of 64 samples keeps at most 64, the exact first tick of each phase and the
    last state."""
    import envs
    from envs import vehicle_env
    from standins import Scripted

    from envs.control import Command

    monkeypatch.setattr(vehicle_env._Samples.__init__, "__defaults__", (64,))
    env = envs.make("unicycle", "mujoco")

    def make(k, t, x):
        phase = "a" if t < 3.0 else ("b" if t < 7.0 else "c")
        return Command(np.array([0.2, 0.3]), phase=phase)

    traj = env.rollout(Scripted(make), np.zeros(3), 10.0, tol=-1.0)
    assert traj.status == "timeout"
    assert 32 <= len(traj) <= 64 and traj.meta["sample_stride"] > 1
    starts = {to: t for t, _, to in traj.phase_changes()}
    dt = env.control_timestep
    assert starts["b"] == pytest.approx(3.0, abs=dt / 2)
    assert starts["c"] == pytest.approx(7.0, abs=dt / 2)
    assert traj.t[-1] == pytest.approx(10.0, abs=dt / 2)
    assert np.all(np.diff(traj.t) > 0)
