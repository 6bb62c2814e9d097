"""Rerun recordings read back: one state sample per tick, the printed final state, every phase
change, the blueprint, MJCF geometry and poses for physics runs, finalised files on failure."""

from __future__ import annotations

import math

import numpy as np
import pytest
from standins import Constant, NaNAfter, UnicycleTurnDriveAlign
from exp_helpers import (blueprint_views,
                         entities, read_entity, static_entities, static_labels)

import envs
from envs import systems
from envs.control import Command
from experiments import runner, scenarios, shapes, viewer
from experiments.recording import Recorder
from experiments.scenarios import Scenario

SCALAR = "Scalars:scalars"
TEXT = "TextLog:text"


def _check_series_match(path, result):
    """States and inputs: one row per trajectory sample, in order, with the same values; the
    last state row is the summary's final state."""
    traj = result.trajectory
    final = result.summary()["final_state"]
    t, step, rows = read_entity(path, "/states", SCALAR)
    assert list(step) == list(range(len(traj)))
    np.testing.assert_allclose(t, traj.t, atol=1e-9)  # ns resolution of the timeline
    np.testing.assert_array_equal(np.array(rows), traj.x)
    assert rows[-1] == final
    _, step, rows = read_entity(path, "/inputs", SCALAR)
    assert list(step) == list(range(len(traj)))
    np.testing.assert_array_equal(np.array(rows), traj.u)


def _check_phase_log(path, traj):
    _, step, rows = read_entity(path, "/phase", TEXT)
    texts = [r[0] for r in rows]
    changes = traj.phase_changes()
    assert len(texts) == len(changes) + 1
    assert texts[0] == f"phase {traj.phase[0]}"
    for (t, a, b), text in zip(changes, texts[1:]):
        assert text == f"phase {a} -> {b}"
    expected_steps = [0] + [k for k in range(1, len(traj)) if traj.phase[k] != traj.phase[k - 1]]
    assert list(step) == expected_steps


def _end_event(path):
    _, _, rows = read_entity(path, "/events", TEXT)
    return rows[-1][0] if rows else None


def test_ideal_model_parking_recording_reads_back(tmp_path):
    path = tmp_path / "park.rrd"
    result = runner.execute(scenarios.resolve("fwd_car", "parallel"), record=path)
    assert result.status == "converged"
    assert result.recording == str(path)
    _check_series_match(path, result)
    _check_phase_log(path, result.trajectory)
    assert len(result.trajectory.phase_changes()) >= 4
    views = blueprint_views(path)
    assert views["vehicle (3D)"] == "3D"
    assert views["path (top view, y up)"] == "2D"
    for name in ("states", "inputs", "guiding functions / diagnostics"):
        assert views[name] == "TimeSeries"
    assert views["phase log"] == "TextLog"
    assert "wheel slip [m/s]" not in views  # no slip on the ideal model
    static = static_entities(path)
    assert {"/world/path", "/top/plane/path", "/world/vehicle/chassis/boxes",
            "/world/vehicle/front_axle/cylinders"} <= static
    assert "/world/path" not in entities(path) - static  # the path is logged once, static
    guiding = [k for k in result.trajectory.diagnostics if k.startswith("V")]
    assert "V" in guiding
    _, _, rows = read_entity(path, "/guiding", SCALAR)
    np.testing.assert_array_equal(
        np.array(rows), np.column_stack([result.trajectory.diagnostics[k] for k in guiding]))
    assert _end_event(path).startswith("end: converged")


def test_vehicle_pose_follows_the_state(tmp_path):
    path = tmp_path / "pose.rrd"
    env = envs.make("unicycle", "kinematic")
    result = runner.run(env, UnicycleTurnDriveAlign(), Scenario(
        "unicycle", "t", x0=(0.3, 1.0, 0.5), tol=1e-9), recorder=Recorder(path))
    _, _, trans = read_entity(path, "/world/vehicle/chassis", "Transform3D:translation")
    _, _, quat = read_entity(path, "/world/vehicle/chassis", "Transform3D:quaternion")
    x = result.trajectory.x
    np.testing.assert_allclose([p[0][:2] for p in trans], x[:, 1:3], atol=1e-6)
    yaw = np.array([2 * math.atan2(q[0][2], q[0][3]) for q in quat])  # xyzw
    np.testing.assert_allclose(np.cos(yaw), np.cos(x[:, 0]), atol=1e-6)
    np.testing.assert_allclose(np.sin(yaw), np.sin(x[:, 0]), atol=1e-6)


def test_long_runs_are_sent_in_chunks_with_the_same_rows(tmp_path):
    path = tmp_path / "chunks.rrd"
    env = envs.make("unicycle", "kinematic", sample_dt=0.01)
    result = runner.run(env, UnicycleTurnDriveAlign(), Scenario(
        "unicycle", "t", x0=(0.0, 0.0, 0.5), tol=1e-9), recorder=Recorder(path, chunk_rows=50))
    assert len(result.trajectory) > 200
    _check_series_match(path, result)


@pytest.mark.parametrize("system,controller,options,status", [
    ("unicycle", Constant([0.0, 1.0]), {"divergence_bound": 5.0}, "diverged"),
    ("fwd_car", Constant([1.0, 0.5]), {}, "left_domain"),
    ("unicycle", NaNAfter([0.1, 0.2], 0.5), {}, "nan"),
])
def test_failing_runs_leave_a_finalised_readable_recording(tmp_path, system, controller,
                                                           options, status):
    path = tmp_path / f"{status}.rrd"
    env = envs.make(system, "kinematic", **options)
    x0 = next(iter(systems.get(system).cases.values())).x0
    result = runner.run(env, controller, Scenario(system, "t", x0=x0, t_final=5.0),
                        recorder=Recorder(path))
    assert result.status == status
    _check_series_match(path, result)
    _check_phase_log(path, result.trajectory)
    assert _end_event(path) == f"end: {status}: {result.reason}"
    assert blueprint_views(path)


def test_bad_input_still_leaves_a_recording_with_the_reason(tmp_path):
    path = tmp_path / "bad.rrd"
    env = envs.make("fwd_car", "kinematic")
    result = runner.run(env, Constant([0.0, 1.0]),
                        Scenario("fwd_car", "t", x0=(3.0, 0.0, 0.0, 0.0)),
                        recorder=Recorder(path))
    assert result.status == "bad_input"
    assert _end_event(path) == f"end: bad_input: {result.reason}"


class _Interrupting:
    """Drives for a while, then the user presses Ctrl-C (inside a controller call)."""

    def reset(self, x0, t0=0.0):
        pass

    def __call__(self, t, x):
        if t >= 1.0:
            raise KeyboardInterrupt
        return Command(np.array([0.0, 0.5]), phase="drive", until=t + 0.25)


def test_interrupted_run_is_recorded_up_to_the_interruption(tmp_path):
    path = tmp_path / "int.rrd"
    env = envs.make("unicycle", "kinematic")
    result = runner.run(env, _Interrupting(), Scenario("unicycle", "t", x0=(0.0, 0.0, 0.5)),
                        recorder=Recorder(path))
    assert result.status == "interrupted"
    assert result.trajectory.t_final == pytest.approx(1.0)
    _check_series_match(path, result)
    assert _end_event(path).startswith("end: interrupted")


class _Broken:
    def reset(self, x0, t0=0.0):
        pass

    def __call__(self, t, x):
        raise ZeroDivisionError("a bug in a controller")


def test_a_programming_error_propagates_but_the_file_is_finalised(tmp_path):
    path = tmp_path / "bug.rrd"
    env = envs.make("unicycle", "kinematic")
    with pytest.raises(ZeroDivisionError):
        runner.run(env, _Broken(), Scenario("unicycle", "t", x0=(0.0, 0.0, 0.5)),
                   recorder=Recorder(path))
    assert _end_event_static(path).startswith("end: error")
    assert blueprint_views(path)


def _end_event_static(path):
    from rerun.chunk import RrdReader

    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path == "/events" and chunk.is_static:
            return chunk.to_record_batch().column(TEXT).to_pylist()[-1][0]
    return ""


def test_quaternion_order_is_converted_from_mujoco():
    q_wxyz = np.array([[math.cos(0.2), 0.0, 0.0, math.sin(0.2)]])
    np.testing.assert_array_equal(shapes.wxyz_to_xyzw(q_wxyz),
                                  [[0.0, 0.0, math.sin(0.2), math.cos(0.2)]])
    np.testing.assert_allclose(shapes.yaw_quaternions(np.array([0.4])),
                               [[0.0, 0.0, math.sin(0.2), math.cos(0.2)]])


@pytest.mark.slow
def test_physics_recording_has_mjcf_geometry_poses_and_slip(tmp_path):
    path = tmp_path / "phys.rrd"
    scenario = scenarios.resolve("fwd_car", "parallel", backend="mujoco", t_final=2.0)
    result = runner.execute(scenario, record=path)
    traj = result.trajectory
    _check_series_match(path, result)
    _check_phase_log(path, traj)
    assert round(traj.t_final / 0.01) + 1 == len(traj)  # one sample per 10 ms tick + the end
    # shapes come from the MJCF: the chassis shell and a wheel's visual cylinder, by geom name
    assert "chassis_shell" in static_labels(path, "/world/vehicle/chassis/boxes", "Boxes3D")
    wheel = static_labels(path, "/world/vehicle/front_left_wheel/cylinders", "Cylinders3D")
    assert wheel == ["front_left_visual"]  # the collision ellipsoid (group 3) is left out
    _, _, quat = read_entity(path, "/world/vehicle/chassis", "Transform3D:quaternion")
    _, _, trans = read_entity(path, "/world/vehicle/chassis", "Transform3D:translation")
    assert len(quat) == len(traj)
    # the root body's pose is the measured state: (x, y) and heading theta (xyzw quaternion)
    theta = traj.x[:, 3]
    yaw = np.array([2 * math.atan2(q[0][2], q[0][3]) for q in quat])
    np.testing.assert_allclose(np.cos(yaw - theta), 1.0, atol=1e-4)
    np.testing.assert_allclose([p[0][:2] for p in trans], traj.x[:, 1:3], atol=1e-6)
    _, _, rows = read_entity(path, "/slip", SCALAR)
    np.testing.assert_array_equal(np.array(rows), traj.slip_speeds())
    assert blueprint_views(path)["wheel slip [m/s]"] == "TimeSeries"


@pytest.mark.slow
def test_snapshot_renders_a_picture_in_the_headless_viewer(tmp_path):
    if not viewer.vulkan_available():
        pytest.skip("no Vulkan driver: " + viewer.VULKAN_HINT)
    from PIL import Image

    rrd, png = tmp_path / "park.rrd", tmp_path / "park.png"
    runner.execute(scenarios.resolve("fwd_car", "parallel"), record=rrd)
    viewer.snapshot(rrd, png, timeout=90)
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    assert img.shape[0] >= 480 and img.shape[1] >= 640
    # not blank: many colours and real contrast (a blank viewer is one flat colour)
    assert img.std() > 10
    assert len(np.unique(img.reshape(-1, 3)[::97], axis=0)) > 50


@pytest.mark.slow
def test_a_run_flushed_many_times_reads_back_as_one_flushed_at_the_end(tmp_path, monkeypatch):
    """With a flush at every look at the clock (every CHECK_EVERY samples), every series of a
    physics run streams in pieces: the file holds the same rows (states, inputs, guiding
    functions, slip, body poses) in order as the trajectory, one phase entry per change, and
    the whole path at the end."""
    from experiments import recording

    monkeypatch.setattr(recording, "FLUSH_EVERY", 0.0)
    path = tmp_path / "flushed.rrd"
    scenario = scenarios.resolve("fwd_car", "parallel", backend="mujoco", t_final=2.0)
    result = runner.execute(scenario, record=path)
    traj = result.trajectory
    assert len(traj) > 3 * recording.CHECK_EVERY
    _check_series_match(path, result)
    _check_phase_log(path, traj)
    guiding = [k for k in traj.diagnostics if k.startswith("V")]
    _, step, rows = read_entity(path, "/guiding", SCALAR)
    assert list(step) == list(range(len(traj)))
    np.testing.assert_array_equal(np.array(rows),
                                  np.column_stack([traj.diagnostics[k] for k in guiding]))
    _, step, rows = read_entity(path, "/slip", SCALAR)
    assert list(step) == list(range(len(traj)))
    np.testing.assert_array_equal(np.array(rows), traj.slip_speeds())
    _, step, trans = read_entity(path, "/world/vehicle/chassis", "Transform3D:translation")
    assert list(step) == list(range(len(traj)))
    np.testing.assert_allclose([p[0][:2] for p in trans], traj.x[:, 1:3], atol=1e-6)
    assert _end_event(path).startswith("end: ")
    from rerun.chunk import RrdReader

    strips = [c for c in RrdReader(str(path)).stream()
              if c.entity_path == "/world/path" and c.is_static]
    assert len(strips) >= 3  # the path so far at each flush, then the whole path
    rb = strips[-1].to_record_batch()
    last = rb.column("LineStrips3D:strips").to_pylist()[-1][0]
    assert len(last) == len(traj)


def test_a_streamed_run_past_its_sample_budget_keeps_its_steps_in_order(tmp_path, monkeypatch):
    """A run that thins its samples while it streams (budget 64, a flush at every look at the
    clock): the file's samples are numbered on in order, at increasing times, without
    repeats, and end at the final state."""
    from envs import trajectory
    from experiments import recording

    monkeypatch.setattr(recording, "FLUSH_EVERY", 0.0)
    monkeypatch.setattr(trajectory.TrajectoryBuilder.__init__, "__defaults__", (64,))
    path = tmp_path / "thinned.rrd"
    env = envs.make("unicycle", "kinematic", sample_dt=0.01)
    result = runner.run(env, Constant([0.3, 0.5]), Scenario("unicycle", "t", x0=(0.0, 0.0, 0.5),
                                                            t_final=10.0),
                        recorder=Recorder(path))
    assert result.trajectory.meta.get("sample_stride", 1) > 1
    t, step, rows = read_entity(path, "/states", SCALAR)
    assert len(t) > 64
    assert list(step) == list(range(len(step)))
    assert np.all(np.diff(t) > 0)
    assert rows[-1] == result.summary()["final_state"]
