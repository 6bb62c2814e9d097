"""Parking with estimated state (the table "Parking with estimated state" of docs/sensing.md).

For each vehicle and its parallel-parking strategy, one nominal run per sensing mode
(``ideal``, ``odometry``, ``fused``; ``envs.sensing``) from the parallel start with sensing
seed 0, on the horizons of the robustness acceptance (:data:`HORIZONS`), success on the true
state (``||x|| <= 2 cm`` held for the convergence hold); the estimate's largest errors over the
run (``envs.sensing.estimation_errors``) and the fixes used and rejected.

Run ``python -m experiments.tables.sensing`` to print the table.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Sequence

import controllers
import envs
from envs.sensing import SENSING, estimation_errors
from experiments import scenarios

HORIZONS = {"unicycle": 60.0, "fwd_car": 120.0, "trailer_robot": 400.0, "fire_truck": 150.0}
"""Horizon [s] per vehicle (as the robustness acceptance uses them)."""
CONTROLLERS = {"unicycle": "guiding", "fwd_car": "guiding-parallel", "trailer_robot": "guiding",
               "fire_truck": "guiding"}
"""The strategy of each vehicle (its default for the parallel start)."""
TOL = 0.02
SEED = 0


@dataclass(frozen=True)
class SensingRun:
    """One row: the run's outcome on the true state and its estimate's errors."""

    system: str
    controller: str
    sensing: str
    status: str
    t_end: float
    final_error: float
    errors: dict[str, float] | None
    fixes_used: int | None
    fixes_rejected: int | None


def run(system: str, sensing: str) -> SensingRun:
    """The run of one row."""
    env = envs.make(system, "mujoco", sensing=sensing, sensing_seed=SEED)
    controller = CONTROLLERS[system]
    tr = env.rollout(controllers.make(env, controller),
                     scenarios.parking_cases(system)["parallel"], HORIZONS[system], tol=TOL)
    meta = tr.meta.get("sensing") or {}
    return SensingRun(system, controller, sensing, tr.status, float(tr.t_final),
                      float(math.sqrt(float(tr.x[-1] @ tr.x[-1]))),
                      estimation_errors(tr, env.system),
                      meta.get("fixes_used"), meta.get("fixes_rejected"))


def rows(systems: Sequence[str] = tuple(HORIZONS)) -> list[SensingRun]:
    return [run(s, mode) for s in systems for mode in SENSING]


def markdown(runs: Sequence[SensingRun]) -> str:
    """The table of docs/sensing.md."""
    lines = ["| vehicle | controller | sensing | status | t [s] | final ‖x‖ | estimate error max "
             "(position / heading / mean NEES) | fixes used / rejected |",
             "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        if r.errors is None:
            est, fixes = "—", "—"
        else:
            e = r.errors
            est = (f"{e['position_error_max'] * 100:.2f} cm / "
                   f"{math.degrees(e['heading_error_max']):.2f} deg / NEES {e['nees_mean']:.2f}")
            fixes = f"{r.fixes_used} / {r.fixes_rejected}"
        lines.append(f"| {r.system} | {r.controller} | {r.sensing} | {r.status} | "
                     f"{r.t_end:.1f} | {r.final_error:.4f} | {est} | {fixes} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", help="one vehicle")
    args = p.parse_args(argv)
    systems = (args.only,) if args.only else tuple(HORIZONS)
    unknown = [s for s in systems if s not in HORIZONS]
    if unknown:
        p.error(f"unknown vehicle {unknown[0]!r}; valid: {', '.join(HORIZONS)}")
    print(markdown(rows(systems)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
