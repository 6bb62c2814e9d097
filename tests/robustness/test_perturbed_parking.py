"""Perturbed parking on the MuJoCo vehicles (docs/robustness.md).

For the two pairs that park nominally from the parallel-parking start
(tests/robustness/test_nominal_parking.py) — unicycle / ``guiding`` and fwd_car /
``guiding-parallel`` — every perturbation family at moderate strength gets a seeded sweep of
10 runs (seed 1, 2 workers, ``case="parallel"``), exactly the CI-sized sweeps of
``experiments.tables.robustness`` whose report is committed in docs/robustness/. Success is
"parked": every position within 2 cm and every angle (steering included) within 1 deg of the
set point at the end (``experiments.sweep`` column ``parked``).

Expected (`python -m experiments.tables.robustness`, parked / 10, converged / 10):

=============== ==================== ============================
family          unicycle / guiding   fwd_car / guiding-parallel
=============== ==================== ============================
none            10 (10)              10 (10)
friction        10 (10)              10 (10)
wheel_friction  10 (10)              10 (10)
mass            10 (10)              10 (10)
wheel_radius    10 (10)              10 (10)
actuator        10 (10)              10 (10)
delay           10 (10)              10 (10)
noise           10 (10)              10 (10)
initial         10 (10)              10 (10)
=============== ==================== ============================

Thresholds. A cell measured at 10/10 must park at least 9/10: one run of margin for
platform float differences (the closest runs end at 1.1 cm and 0.8 deg, near the 1 deg
edge, and a switching-surface crossing can move by one control tick). A cell below 10/10 is
a *finding*, not a threshold to meet: the test asserts the measured count within +-2 runs,
so that a regression and a fix both fail the test (update ``MEASURED`` then, never widen the
band). There is no finding at present.

The unicycle / ``guiding`` pair used to miss under noise (8: two timeouts with the heading
left at 2 and 28 deg) and initial (7: three offset starts ended in "Step 1 did not reach the
impasse set"). The cause: the robot coasts past each Step-1 surface (about 0.01 rad after a
turn, 7 mm after a drive), so from starts with x > 0 and theta > 0 Step 1 alternated between its
two surfaces in a limit cycle wider than ``impasse_tol`` until its pass bound failed the run.
The fix is the car's: a slow approach to each surface (``approach_time`` 0.2 s, floor 0.1, in
the unicycle's sampled defaults, controllers/guiding/chapter2.py). All its cells now park
10/10 (worst: noise, 0.71 cm and 0.63 deg).

fwd_car / guiding-parallel used to miss under mass (8), wheel_radius (0), actuator (1), delay
(4), noise (0) and initial (0); the causes and the fixes (controllers/guiding/car.py,
docs/guiding/chapter2.md "Parallel parking on the physics model") were: the car coasting ~2 cm
past each switching surface (0.02 rad of heading at pi/4 steering, at the disturbance
tolerance), which restarted Step 1 from mid-manoeuvre and made every Subalgorithm-1 pass
overshoot theta; an open-loop arc (2.92) that misses y = 0 when the realised curvature is
1-3 % off; and a Step-2 guard that fell below the switch tolerance near the goal. All its
cells now park 10/10. Without the measurement filter (``filter_tau``, now a physics default,
docs/robustness/mechanisms.md section 3) the slowest run, under noise, converged at 29.0 s of
the 30 s budget after two Subalgorithm-1 passes on noise-sized headings; with it the slowest
converges at 26.7 s (initial) and the farthest ends 0.99 cm / 0.22 deg from the goal.

No row may be an infrastructure failure (``error``, ``wall_timeout``, ``crashed``): those
are bugs, not findings. The whole module takes about 70 s on 2 cores.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.tables.robustness import FAMILIES, N_RUNS, Cell, ci_cells
from experiments.sweep import CRASHED, ERROR, WALL_TIMEOUT, read_table, sweep

PAIRS = (("unicycle", "guiding"), ("fwd_car", "guiding-parallel"))

MEASURED: dict[tuple[str, str], dict[str, int]] = {
    ("unicycle", "guiding"): {
        "none": 10, "friction": 10, "wheel_friction": 10, "mass": 10, "wheel_radius": 10,
        "actuator": 10, "delay": 10, "noise": 10, "initial": 10,
    },
    ("fwd_car", "guiding-parallel"): {
        "none": 10, "friction": 10, "wheel_friction": 10, "mass": 10, "wheel_radius": 10,
        "actuator": 10, "delay": 10, "noise": 10, "initial": 10,
    },
}
"""Parked runs out of ``N_RUNS`` measured per (pair, family); see the module docstring."""

REPORT_ONLY: dict[tuple[str, str], dict[str, int]] = {
    # In the committed report only (their 400 s / 120 s horizons make the sweeps too long to
    # re-run here); their worst errors are in docs/robustness.md.
    ("trailer_robot", "guiding"): {"none": 10, "friction": 10},
    ("fire_truck", "guiding"): {"none": 10, "friction": 10},
}

PLATFORM_MARGIN = 1
"""Runs a 10/10 cell may lose to platform float differences."""
FINDING_BAND = 2
"""How far a finding's count may move (either way) before the test calls it a change."""

REPORT_DIR = Path(__file__).resolve().parents[2] / "docs" / "robustness"


def _cells() -> list[Cell]:
    return [Cell(s, c, f) for s, c in PAIRS for f in FAMILIES]


def _id(cell: Cell) -> str:
    return f"{cell.system}/{cell.controller}/{cell.family}"


def _check(measured: int, parked: int, label: str) -> None:
    if measured == N_RUNS:
        assert parked >= N_RUNS - PLATFORM_MARGIN, (
            f"{label}: parked {parked}/{N_RUNS}, measured {measured}")
    else:
        assert abs(parked - measured) <= FINDING_BAND, (
            f"{label}: parked {parked}/{N_RUNS}, measured {measured} (a finding: if the "
            f"behaviour really changed, update MEASURED and the module docstring)")


@pytest.mark.slow
@pytest.mark.parametrize("cell", _cells(), ids=_id)
def test_perturbed_parking_sweep(cell: Cell, tmp_path: Path) -> None:
    summary = sweep(cell.config(), tmp_path / cell.directory, workers=2, progress=False)
    rows = read_table(tmp_path / cell.directory)
    assert sorted(r["index"] for r in rows) == list(range(N_RUNS)), summary
    broken = [(r["index"], r["status"], r["reason"]) for r in rows
              if r["status"] in (ERROR, WALL_TIMEOUT, CRASHED)]
    assert not broken, f"{_id(cell)}: runs that did not run: {broken}"
    parked = sum(bool(r["parked"]) for r in rows)
    _check(MEASURED[(cell.system, cell.controller)][cell.family], parked, _id(cell))
    # "parked" is the specification: every such run is inside 2 cm / 1 deg in every variable.
    for r in rows:
        if r["parked"]:
            assert r["position_error"] <= 0.02 * 2 ** 0.5 + 1e-12, r
            assert r["max_angle_error_deg"] <= 1.0, r
    # the committed table of the cell (docs/robustness/) is what the sweep writes today (rows
    # by run index: a file's rows are in the order the runs finished)
    assert rows == read_table(REPORT_DIR / cell.directory), _id(cell)


def test_committed_report_matches_measured() -> None:
    """The committed CI-sized report (docs/robustness/) holds every CI cell, 10 runs each,
    with the parked counts stated above; a regeneration that changes them must update this
    module too (same bands as the sweeps)."""
    assert (REPORT_DIR / "report.md").is_file()
    assert (REPORT_DIR / "plots" / "success_rates.png").is_file()
    for cell in ci_cells():
        rows = read_table(REPORT_DIR / cell.directory)
        assert len(rows) == N_RUNS, cell
        parked = sum(bool(r["parked"]) for r in rows)
        measured = {**MEASURED, **REPORT_ONLY}[(cell.system, cell.controller)]
        _check(measured[cell.family], parked, _id(cell))


def test_ci_cells_cover_every_family() -> None:
    assert "all" not in FAMILIES and len(FAMILIES) == 9
    labels = {(c.system, c.controller, c.family) for c in ci_cells()}
    for system, controller in PAIRS:
        assert {(system, controller, f) for f in FAMILIES} <= labels
    assert ("trailer_robot", "guiding", "friction") in labels
    assert ("fire_truck", "guiding", "none") in labels
    assert len(labels) == len(ci_cells()) == 22
