"""experiments/bench/sensing_fingerprint.py: fingerprints that are reproducible, that change with
the estimate, and a comparison that names the runs that differ."""

from __future__ import annotations

import json

import pytest

from experiments.bench import sensing_fingerprint as fp


def test_a_driven_estimator_fingerprint_is_reproducible_and_follows_the_estimate():
    """The relocking drive relocks once (the guard it is there to cover); the same drive gives
    the same fingerprint, and the wheel-spinning drive (another estimate) another one."""
    relock = fp._driven("relock")
    assert relock["counts"][2] == 1
    assert fp._driven("relock") == relock
    assert fp._driven("spin")["estimate"] != relock["estimate"]


def test_compare_names_the_runs_that_differ(tmp_path, capsys):
    a, b, c = (tmp_path / f"{n}.json" for n in "abc")
    a.write_text(json.dumps({"x": {"estimate": "1"}, "y": {"estimate": "2"}}))
    b.write_text(json.dumps({"x": {"estimate": "1"}, "y": {"estimate": "2"}}))
    c.write_text(json.dumps({"x": {"estimate": "1"}, "y": {"estimate": "3"}}))
    assert fp.main(["compare", str(a), str(b)]) == 0
    assert "2 runs identical bit for bit" in capsys.readouterr().out
    assert fp.main(["compare", str(a), str(c)]) == 1
    assert capsys.readouterr().out.splitlines() == ["differs: y"]


def test_compare_of_a_missing_file_is_one_line_and_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        fp.main(["compare", str(tmp_path / "none.json"), str(tmp_path / "none.json")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no fingerprint file" in err and "record" in err
