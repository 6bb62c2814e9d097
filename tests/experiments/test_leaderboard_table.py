"""The committed leaderboard's generator (experiments.tables.leaderboard): an atlas read from
disk as it stands (finished cells summarised, unfinished ones pending, the early stop applied
as the atlas applies it), the page's verdicts and break points from the cells, and the
committed page regenerating from the committed atlases."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from experiments import atlas as A
from experiments.tables import leaderboard as L

TINY = A.AtlasConfig(system="unicycle", n=2, seed=2003, env="kinematic", t_final=10.0,
                     run_timeout=60.0, controllers=("guiding", "polar"),
                     families=("delay",), magnitudes=(0.0, 1.0, 2.0))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("board")
    result = A.atlas(TINY, root / "unicycle", workers=2, progress=False, plots=False)
    return root, result


def test_collect_reads_a_finished_atlas_as_the_atlas_wrote_it(tiny):
    root, result = tiny
    read = A.collect(root / "unicycle")
    assert [c.to_json() for c in read.cells] == [c.to_json() for c in result.cells]
    assert [s.to_json() for s in read.scores] == [s.to_json() for s in result.scores]
    assert not any(c.pending for c in read.cells)


def test_an_unfinished_cell_is_pending_and_the_page_says_so(tiny, tmp_path):
    root, _ = tiny
    copy = tmp_path / "unicycle"
    shutil.copytree(root / "unicycle", copy)
    cell = A.cell_dir(copy, "polar", "delay", 1.0)
    results = cell / "results.csv"
    lines = results.read_text().splitlines()
    results.write_text("\n".join(lines[:-1]) + "\n")  # one run of the cell not finished
    read = A.collect(copy)
    pending = [c for c in read.cells if c.pending]
    assert [(c.controller, c.magnitude) for c in pending] == [("polar", 1.0)]
    assert pending[0].success_rate is None and not pending[0].stopped
    b = L.board("unicycle", tmp_path)
    assert b.pending == 1
    text = L.page([b], n=TINY.n, seed=TINY.seed)
    assert "1 cells pending" in text
    polar = next(line for line in text.splitlines() if line.startswith("| polar | baseline"))
    assert "pending" in polar


def test_verdicts_and_break_points_follow_the_cells(tiny):
    root, result = tiny
    b = L.board("unicycle", root)
    text = L.page([b], n=TINY.n, seed=TINY.seed)
    by = {(s.controller, s.family): s for s in result.scores}
    g, p = by[("guiding", "delay")], by[("polar", "delay")]
    key = lambda s: (-1 if s.margin is None else s.margin, s.score)  # noqa: E731
    expected = ("thesis ahead" if key(g) > key(p) else "baseline ahead" if key(g) < key(p)
                else "tie")
    verdict = next(line for line in text.splitlines() if line.startswith("| delay | guiding"))
    assert verdict.endswith(f"| {expected} |")
    cells = sorted((c for c in result.cells if c.controller == "guiding"),
                   key=lambda c: c.magnitude)
    first_fail = next((c for c in cells if c.stopped or c.success_rate < A.MARGIN_RATE), None)
    breaks = next(line for line in text.splitlines() if line.startswith("| guiding | ")
                  and "thesis" not in line)
    if first_fail is None:
        assert "never on the grid" in breaks
    else:
        assert f"| {first_fail.magnitude:g} " in breaks
    assert L.thesis_controllers("unicycle") >= {"guiding", "interception"}
    assert "polar" not in L.thesis_controllers("unicycle")


def test_the_committed_page_regenerates_from_the_committed_atlases(tmp_path):
    if not L.PAGE.exists():
        pytest.skip("no committed leaderboard yet")
    text = L.page([L.board(s) for s in L.SYSTEMS])
    assert text == L.PAGE.read_text()
    for s in L.SYSTEMS:
        b = L.board(s)
        if b.result is not None:
            cfg = b.result.config
            assert (cfg.seed, cfg.n, cfg.env) == (L.SEED, L.N_RUNS, "mujoco"), s
            assert cfg == L.config(s), f"{s}: the committed atlas is not the default grid"
