"""``experiments.bench.fingerprint``: a run's fingerprint is reproducible, and one bit of one
float, a recorded series or the end of a run changes it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import envs
from experiments import runner, scenarios
from experiments.bench import fingerprint
from experiments.recording import Recorder
from standins import UnicycleTurnDriveAlign


def _run(tmp_path, name):
    scenario = scenarios.custom("unicycle", (0.5, 1.0, 0.3), backend="kinematic", t_final=10.0)
    recorder = Recorder(tmp_path / f"{name}.rrd")
    result = runner.run(envs.make("unicycle", "kinematic"), UnicycleTurnDriveAlign(), scenario,
                        recorder=recorder)
    return result, recorder.path


def test_the_same_run_twice_has_the_same_fingerprint_and_one_bit_changes_it(tmp_path):
    (a, path_a), (b, path_b) = _run(tmp_path, "a"), _run(tmp_path, "b")
    fa, fb = (fingerprint.trajectory_fingerprint(r.trajectory) for r in (a, b))
    assert fa == fb and fingerprint.differences(fa, fb) == []
    ra, rb = fingerprint.recording_fingerprint(path_a), fingerprint.recording_fingerprint(path_b)
    assert ra == rb and "series /states [sim_time,step,Scalars:scalars]" in ra

    traj = b.trajectory
    x = traj.x.copy()
    x[-1, 0] = np.nextafter(x[-1, 0], np.inf)  # one bit of one state
    changed = fingerprint.trajectory_fingerprint(dataclasses.replace(traj, x=x))
    assert fingerprint.differences(fa, changed) == [f"/x: {fa['x']!r} != {changed['x']!r}"]
    ended = fingerprint.trajectory_fingerprint(dataclasses.replace(traj, status="timeout"))
    assert [d.split(":")[0] for d in fingerprint.differences(fa, ended)] == ["/status"]


def test_compare_exits_non_zero_on_a_difference_and_names_it(tmp_path, capsys):
    before = {"run": {"x": "00", "rrd": {"series /states": "aa"}}}
    after = {"run": {"x": "00", "rrd": {"series /states": "ab"}}}
    for name, value in (("before", before), ("after", after)):
        (tmp_path / f"{name}.json").write_text(json.dumps(value))
    same = fingerprint.main(["--compare", str(tmp_path / "before.json"),
                             str(tmp_path / "before.json")])
    assert same == 0 and capsys.readouterr().out.strip() == "identical"
    assert fingerprint.main(["--compare", str(tmp_path / "before.json"),
                             str(tmp_path / "after.json")]) == 1
    out = capsys.readouterr().out
    assert "/run/rrd/series /states: 'aa' != 'ab'" in out and "1 differences" in out


def test_a_missing_file_is_one_line_and_exit_2(tmp_path, capsys):
    assert fingerprint.main(["--compare", str(tmp_path / "none.json"),
                             str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot read the fingerprint files" in err


@pytest.mark.parametrize("bad", [["--t-final", "0", "out.json"], []])
def test_bad_arguments_exit_with_a_usage_error(bad):
    with pytest.raises(SystemExit) as exc:
        fingerprint.main(bad)
    assert exc.value.code == 2
