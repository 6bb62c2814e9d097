"""Parking on fresh worlds: the thesis' controllers under every perturbation at once.

For each vehicle's thesis controllers, the family ``all`` (every model, loop and world family
of docs/robustness/atlas.md at once) at magnitude 0.5 (``moderate``), ``N_RUNS`` runs from the
parallel-parking start with the seed :data:`SEED`, which no test and no tuning of a controller
used before: the worlds are draws nobody chose. Success is "parked" (every position within
2 cm and every angle, modulo 2π, within 1° of the set point at the end; the sweep table's
``parked`` column). The horizons are the acceptance horizons per vehicle.

The target is a parking rate whose Wilson 95 % lower bound is at least :data:`TARGET_LOW`
(with 20 runs: all 20). A pair that meets it is asserted to meet it. A pair that does not is a
*finding* (:data:`FINDINGS`, the measured count; the mechanisms in
docs/robustness/mechanisms.md): the test asserts the count within :data:`FINDING_BAND`, so that
both a regression and a fix fail the test and are seen, never a silently lowered target.

Nominal parking (magnitude 0) of the same pairs is 100 %: every run of the sweep parks (all
runs see the same world there, so two suffice).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.report import wilson_interval
from experiments.sweep import CRASHED, ERROR, WALL_TIMEOUT, SweepConfig, read_table, sweep

SEED = 31415
N_RUNS = 20
TARGET_LOW = 0.8
FINDING_BAND = 2

HORIZONS = {
    ("unicycle", "guiding"): 60.0,
    ("fwd_car", "guiding-parallel"): 120.0,
    ("fwd_car", "interception"): 120.0,
    ("trailer_robot", "guiding"): 400.0,
    ("fire_truck", "guiding"): 150.0,
}
"""The pairs and their horizons [s]."""

FINDINGS: dict[tuple[str, str], int] = {
    ("unicycle", "guiding"): 19,  # one controller_failure
    ("trailer_robot", "guiding"): 19,  # a Step 2c that cannot move mu: mechanisms.md section 2
    ("fire_truck", "guiding"): 17,  # timeouts of Step 2's cycles: mechanisms.md sections 2 and 5
}
"""Parked runs out of N_RUNS measured for the pairs below the target (with 20 runs the target
needs all 20: 19 of 20 has a Wilson lower bound of 0.76)."""


def _config(system: str, controller: str, magnitude: float, n: int) -> SweepConfig:
    return SweepConfig(system=system, controller=controller, family="all",
                       magnitude=magnitude, n=n, seed=SEED, env="mujoco", case="parallel",
                       t_final=HORIZONS[(system, controller)])


def _rows(cfg: SweepConfig, out: Path) -> list[dict]:
    sweep(cfg, out, workers=2, progress=False)
    rows = read_table(out)
    assert sorted(r["index"] for r in rows) == list(range(cfg.n))
    broken = [(r["index"], r["status"], r["reason"]) for r in rows
              if r["status"] in (ERROR, WALL_TIMEOUT, CRASHED)]
    assert not broken, f"runs that did not run: {broken}"
    return rows


def _id(pair: tuple[str, str]) -> str:
    return "/".join(pair)


@pytest.mark.slow
@pytest.mark.parametrize("pair", list(HORIZONS), ids=_id)
def test_all_families_at_moderate_on_fresh_worlds(pair: tuple[str, str], tmp_path: Path) -> None:
    rows = _rows(_config(*pair, 0.5, N_RUNS), tmp_path / "all")
    parked = sum(bool(r["parked"]) for r in rows)
    statuses = sorted({r["status"] for r in rows})
    low, _ = wilson_interval(parked, N_RUNS)
    if pair in FINDINGS:
        assert abs(parked - FINDINGS[pair]) <= FINDING_BAND, (
            f"{_id(pair)}: parked {parked}/{N_RUNS} ({statuses}), measured {FINDINGS[pair]}: "
            f"if the behaviour really changed, update FINDINGS and docs/robustness/")
        assert low < TARGET_LOW, f"{_id(pair)} now meets the target: remove it from FINDINGS"
    else:
        assert low >= TARGET_LOW, (
            f"{_id(pair)}: parked {parked}/{N_RUNS}, Wilson 95 % lower bound {low:.2f} < "
            f"{TARGET_LOW} ({statuses})")
    for r in rows:  # "parked" is the specification: inside 2 cm / 1 deg in every variable
        # the sweep's rollout stops inside the parking box, so a converged run is parked
        assert r["parked"] or r["status"] != "converged", r
        if r["parked"]:
            assert r["position_error"] <= 0.02 * 2 ** 0.5 + 1e-12, r
            assert r["max_angle_error_deg"] <= 1.0, r


@pytest.mark.slow
@pytest.mark.parametrize("pair", list(HORIZONS), ids=_id)
def test_nominal_parking_is_certain(pair: tuple[str, str], tmp_path: Path) -> None:
    rows = _rows(_config(*pair, 0.0, 2), tmp_path / "nominal")
    assert all(r["parked"] for r in rows), [(r["status"], r["reason"]) for r in rows]
    assert rows[0]["final_state"] == rows[1]["final_state"]  # magnitude 0: the same world
