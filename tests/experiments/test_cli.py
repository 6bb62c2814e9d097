"""``nhpark``: every command, the JSON contract, and clear errors for bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from exp_helpers import read_entity

import controllers
from envs import systems
from experiments import cli

CONTRACT = ("status", "reason", "final_state", "final_error", "t_converged", "n_switches",
            "path_length", "max_slip", "wall_time", "sim_time", "interception_error_max")


def _run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_systems_json_lists_the_whole_catalogue(capsys):
    code, out, _ = _run(["systems", "--json"], capsys)
    assert code == 0
    listed = {d["name"]: d for d in json.loads(out)}
    assert list(listed) == systems.names()
    car = listed["fwd_car"]
    assert (car["n"], car["m"]) == (4, 2)
    assert car["fields"] == [["1", "0", "0", "0"], ["0", "cos(theta)", "sin(theta)", "tan(phi)"]]
    assert car["nilpotent"] == "not nilpotent"
    assert "parallel" in car["case_names"] and "ch2-fig2.9" in car["case_names"]
    for d in listed.values():
        assert d["rank_condition"]["holds"], d["name"]


def test_systems_human_readable(capsys):
    code, out, _ = _run(["systems"], capsys)
    assert code == 0
    assert "fwd_car" in out and "rank condition" in out and "cases:" in out


def test_controllers_json_and_filter(capsys):
    code, out, _ = _run(["controllers", "--json"], capsys)
    assert code == 0
    pairs = json.loads(out)
    assert {"system": "fwd_car", "controller": "guiding-parallel"}.items() <= next(
        p for p in pairs if p["controller"] == "guiding-parallel").items()
    code, out, _ = _run(["controllers", "--system", "fwd_car", "--json"], capsys)
    assert code == 0 and {p["system"] for p in json.loads(out)} == {"fwd_car"}


def test_run_ideal_model_json_has_the_contract_fields(tmp_path, capsys):
    rrd = tmp_path / "k.rrd"
    code, out, _ = _run(["run", "--system", "fwd_car", "--controller", "guiding-parallel",
                         "--record", str(rrd), "--json"], capsys)
    assert code == 0
    s = json.loads(out)
    for key in CONTRACT:
        assert key in s
    assert s["status"] == "converged" and s["env"] == "kinematic" and s["case"] == "parallel"
    assert s["final_error"] <= 1e-6
    # the recording's last state sample is the printed final state
    _, _, rows = read_entity(rrd, "/states", "Scalars:scalars")
    assert rows[-1] == s["final_state"]


def test_run_human_readable_summary(capsys):
    code, out, _ = _run(["run", "--system", "unicycle", "--controller", "guiding",
                         "--case", "ch2-fig2.1"], capsys)
    assert code == 0
    assert "status        converged" in out and "phases" in out


def test_run_custom_x0_params_and_strict(capsys):
    code, out, _ = _run(["run", "--system", "fwd_car", "--x0=0,0,0.3,0", "--param",
                         "alpha=10", "--t-final", "0.5", "--json", "--strict"], capsys)
    s = json.loads(out)
    assert s["x0"] == [0, 0, 0.3, 0] and s["status"] == "timeout"
    assert code == 1  # --strict: not converged


def test_a_parameter_per_input_is_a_comma_separated_list():
    """``--param bounds=0.4,1`` is one bound per input (a tuple of numbers); a comma in a
    value that is not all numbers stays the string it was."""
    from experiments.cli import parse_params

    assert parse_params(["bounds=0.4,1", "alpha=10", "mode=a,b"], "--param") == {
        "bounds": (0.4, 1), "alpha": 10, "mode": "a,b"}
    ctrl = controllers.make("trailer_robot", "guiding", bounds=parse_params(
        ["bounds=0.4,1"], "--param")["bounds"])
    assert ctrl.bounds.limits == (0.4, 1.0)


def test_run_scenario_file(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[[scenario]]\nname = "mine"\nsystem = "fwd_car"\nx0 = [0, 0, 0.2, 0]\n'
                    '[[scenario]]\nname = "other"\nsystem = "unicycle"\ncase = "ch2-fig2.1"\n'
                    'controller = "guiding"\n')
    code, out, _ = _run(["run", "--scenario", str(path), "--name", "mine", "--json"], capsys)
    s = json.loads(out)
    assert code == 0 and s["case"] == "mine" and s["x0"] == [0, 0, 0.2, 0]
    code, _, err = _run(["run", "--scenario", str(path)], capsys)
    assert code == 2 and "pick one with --name (mine, other)" in err
    # the command line overrides the file: another env (its own default options and tol)
    code, out, _ = _run(["run", "--scenario", str(path), "--name", "mine", "--env", "mujoco",
                         "--t-final", "0.2", "--json"], capsys)
    s = json.loads(out)
    assert code == 0 and s["env"] == "mujoco" and s["tol"] == 0.02


@pytest.mark.slow
def test_run_mujoco_console_script_with_recording(tmp_path):
    rrd = tmp_path / "m.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "run", "--system", "fwd_car", "--controller",
         "guiding-parallel", "--env", "mujoco", "--t-final", "3", "--record", str(rrd),
         "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    for key in CONTRACT:
        assert key in s
    assert s["env"] == "mujoco" and s["max_slip"] is not None and s["max_slip"] >= 0
    assert s["recording"] == str(rrd) and rrd.stat().st_size > 0
    _, step, _ = read_entity(rrd, "/states", "Scalars:scalars")
    assert len(step) == s["n_samples"]


@pytest.mark.parametrize("argv,needle", [
    (["run", "--system", "nope"], "valid systems: unicycle, unicycle_chained"),
    (["run", "--system", "fwd_car", "--controller", "nope"], "valid: guiding"),
    (["run", "--system", "fwd_car", "--case", "nope"], "valid cases: ch2-fig2.5"),
    (["run", "--system", "fwd_car", "--env", "gazebo"], "choose from 'kinematic', 'mujoco'"),
    (["run", "--system", "fwd_car", "--x0", "0,a,0,0"], "--x0: 'a' is not a number"),
    (["run", "--system", "fwd_car", "--x0", "0,0"], "needs 4 values (phi, x, y, theta)"),
    (["run", "--system", "fwd_car", "--case", "parallel", "--x0", "0,0,0,0"],
     "at most one of --case, --x0, --scenario"),
    (["run", "--system", "fwd_car", "--param", "alpha"], "--param: expected key=value"),
    (["run", "--system", "fwd_car", "--param", "beta=2"], "unknown parameter(s) beta"),
    (["run", "--system", "fwd_car", "--record", "out.txt"], "must end in .rrd"),
    (["run"], "--system is required"),
    (["run", "--system", "fwd_car", "--env-option", "bogus=1"], "bogus"),
    (["run", "--system", "fwd_car", "--record", "/proc/nope/out.rrd"], "--record: cannot write"),
    (["validate", "--system", "brockett"], "valid systems: unicycle, fwd_car, trailer_robot"),
    (["snapshot", "/nonexistent.rrd", "out.png"], "no recording at"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    ([], "give a command: systems, controllers, run, validate, snapshot"),
])
def test_bad_arguments_exit_2_with_a_clear_message(argv, needle, capsys):
    code, _, err = _run(argv, capsys)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err


def test_start_outside_the_domain_is_bad_input_with_json(capsys):
    code, out, _ = _run(["run", "--system", "fwd_car", "--x0=2,0,0,0", "--json"], capsys)
    assert code == 2
    s = json.loads(out)
    assert s["status"] == "bad_input" and "outside the valid domain" in s["reason"]


def test_console_script_bad_argument_has_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "experiments.cli", "run", "--system", "nope"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "unknown system 'nope'" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_snapshot_command(tmp_path, capsys):
    from experiments import viewer

    if not viewer.vulkan_available():
        pytest.skip("no Vulkan driver: " + viewer.VULKAN_HINT)
    rrd, png = tmp_path / "u.rrd", tmp_path / "u.png"
    assert cli.main(["run", "--system", "unicycle", "--controller", "guiding", "--record",
                     str(rrd)]) == 0
    code, out, _ = _run(["snapshot", str(rrd), str(png)], capsys)
    assert code == 0 and png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_validate_passes_the_open_loop_report_through_as_json(capsys):
    code, out, _ = _run(["validate", "--system", "unicycle", "--json"], capsys)
    assert code == 0
    report = json.loads(out)
    assert report["system"] == "unicycle" and report["patterns"]
    for name, row in report["patterns"].items():
        for key in ("position_gap", "angle_gap", "lateral_slip_rms", "lateral_slip_max"):
            assert key in row, (name, key)


class _TerminatedAt(object):
    """Idles; at sim time ``t_kill`` the process receives SIGTERM (as from ``kill``)."""

    def __init__(self, t_kill: float) -> None:
        self.t_kill = t_kill

    def reset(self, x0, t0=0.0):
        pass

    def __call__(self, t, x):
        import os
        import signal

        import numpy as np

        from envs.control import Command

        if t >= self.t_kill:
            os.kill(os.getpid(), signal.SIGTERM)
        return Command(np.zeros(2), phase="idle")


@pytest.mark.slow
def test_terminated_physics_run_still_leaves_a_finalised_recording(tmp_path, capsys,
                                                                   monkeypatch):
    import signal

    import envs
    from experiments import runner

    monkeypatch.setattr(runner, "build", lambda scenario: (
        envs.make("unicycle", "mujoco"), _TerminatedAt(1.0)))
    rrd = tmp_path / "long.rrd"
    code, out, _ = _run(["run", "--system", "unicycle", "--env", "mujoco", "--t-final",
                         "600", "--record", str(rrd), "--json"], capsys)
    assert code == 130
    s = json.loads(out)
    assert s["status"] == "interrupted" and 1.0 <= s["sim_time"] < 1.1
    _, step, rows = read_entity(rrd, "/states", "Scalars:scalars")
    assert len(step) == s["n_samples"] and rows[-1] == s["final_state"]
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # handler restored
