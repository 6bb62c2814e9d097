"""Nominal parking of the thesis' controllers on the MuJoCo vehicles (docs/physics_parking.md).

For every vehicle x thesis controller and every start (the catalogue's thesis cases and a
parallel-parking case), one rollout on the physics model (``envs.make(name, "mujoco")`` with the
controller's sampled defaults, ``controllers.make(env, ...)``) and one on the ideal
model (``envs.make(name, "kinematic")``, the controller's ideal-model defaults), and the final
error per configuration variable against the nominal threshold of the issue: 2 cm in every
position, 1 deg in every angle.

Run ``python -m experiments.tables.physics_parking`` to print the table of
``docs/physics_parking.md`` (``--json`` for the raw numbers, ``--only SYSTEM[/CONTROLLER]``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

import controllers
import envs
from envs import systems
from envs.drift_free import ParkingTolerance
from experiments import scenarios

POSITION_TOL = ParkingTolerance().position
"""Nominal threshold on every position coordinate [m] (``DriftFreeSystem.parking_tolerance``)."""
ANGLE_TOL = ParkingTolerance().angle
"""Nominal threshold on every angle (headings, steering) [rad]."""
PHYSICS_TOL = ANGLE_TOL
"""Convergence radius ||x|| <= tol of the physics rollout: a ball inside the threshold box
(1 deg = 1.75 cm), so a converged run meets the threshold in every variable."""
IDEAL_TOL = 1e-9
"""Convergence radius of the ideal-model rollout (the thesis' exact claims)."""



@dataclass(frozen=True)
class ParkingCase:
    """One start of one (vehicle, controller) pair.

    Attributes:
        system, controller: catalogue and registry names.
        case: the catalogue case name, or ``"parallel"`` for the lateral-offset start.
        x0: start in the system's state ordering.
        params: controller parameters of the case (e.g. the thesis' alpha), on both backends.
        t_final: physics horizon [s] (the ideal model gets the same).
    """

    system: str
    controller: str
    case: str
    x0: tuple[float, ...]
    params: dict[str, Any] = field(default_factory=dict)
    t_final: float = 60.0

    @property
    def label(self) -> str:
        return f"{self.system}/{self.controller}/{self.case}"


@dataclass
class ParkingResult:
    """Outcome of one rollout.

    Attributes:
        backend: ``"mujoco"`` or ``"kinematic"``.
        status, reason: of the rollout (``envs.trajectory`` statuses).
        t_end: time at which it ended [s].
        errors: final error per state variable, in cm (positions) or deg (angles).
        within: every variable inside the nominal threshold (2 cm / 1 deg).
        max_lateral_slip, rms_lateral_slip: across-wheel slip speed [mm/s] over all wheels
            and samples (physics only, else NaN).
        max_along_slip: along-wheel slip speed [mm/s] (physics only).
        cpu: process time of the rollout [s].
        n_phases: number of strategy phase changes along the run.
    """

    backend: str
    status: str
    reason: str
    t_end: float
    errors: dict[str, float]
    within: bool
    max_lateral_slip: float
    rms_lateral_slip: float
    max_along_slip: float
    cpu: float
    n_phases: int

    def worst(self, kind: str) -> float:
        """Largest |error| among positions (``"cm"``) or angles (``"deg"``)."""
        vals = [abs(v) for k, v in self.errors.items() if _unit_of(k) == kind]
        return max(vals) if vals else 0.0


def _unit_of(name: str) -> str:
    return "cm" if name.endswith("[cm]") else "deg"


def final_errors(system: str, x: np.ndarray) -> dict[str, float]:
    """Final error per state variable: ``{"x [cm]": ..., "theta [deg]": ...}``."""
    sys = systems.get(system)
    e = np.asarray(x, dtype=float) - np.asarray(sys.set_point, dtype=float)
    out = {}
    for var, v in zip(sys.states, e):
        name = var.name
        if not var.is_angle:
            out[f"{name} [cm]"] = float(v) * 100.0
        else:
            out[f"{name} [deg]"] = math.degrees(float(v))
    return out


def within_threshold(system: str, x: np.ndarray) -> bool:
    """Every position within 2 cm and every angle within 1 deg of the set point."""
    sys = systems.get(system)
    e = np.abs(np.asarray(x, dtype=float) - np.asarray(sys.set_point, dtype=float))
    tol = sys.parking_tolerance
    for var, v in zip(sys.states, e):
        limit = tol.angle if var.is_angle else tol.position
        if not v <= limit:
            return False
    return True


def run(case: ParkingCase, backend: str = "mujoco") -> ParkingResult:
    """One rollout of ``case`` on ``backend`` and its measured outcome."""
    env = envs.make(case.system, backend)
    ctrl = controllers.make(env, case.controller, **case.params)
    tol = PHYSICS_TOL if backend == "mujoco" else IDEAL_TOL
    start = time.process_time()
    tr = env.rollout(ctrl, np.array(case.x0, dtype=float), case.t_final, tol=tol)
    cpu = time.process_time() - start
    slip = tr.channels.get("slip")
    if slip is not None and slip.size:
        lat = np.abs(slip[..., 1])
        max_lat, rms_lat = float(lat.max()) * 1e3, float(np.sqrt(np.mean(lat ** 2))) * 1e3
        max_along = float(np.abs(slip[..., 0]).max()) * 1e3
    else:
        max_lat = rms_lat = max_along = math.nan
    return ParkingResult(
        backend=backend, status=tr.status, reason=tr.reason, t_end=tr.t_final,
        errors=final_errors(case.system, tr.x_final),
        within=within_threshold(case.system, tr.x_final),
        max_lateral_slip=max_lat, rms_lateral_slip=rms_lat, max_along_slip=max_along,
        cpu=cpu, n_phases=len(tr.phase_changes()))


def _case(system: str, controller: str, case: str, t_final: float,
          params: dict[str, Any] | None = None, x0: Sequence[float] | None = None) -> ParkingCase:
    sys = systems.get(system)
    if x0 is None:
        c = sys.cases[case]
        x0 = c.x0
        if params is None:  # the case's thesis parameters, by the scenarios' rule
            params = dict(scenarios.thesis(system, case, controller=controller).params)
    return ParkingCase(system, controller, case, tuple(float(v) for v in x0),
                       dict(params or {}), t_final)


def cases() -> list[ParkingCase]:
    """Every (vehicle, thesis controller, start) measured; only registered pairs."""
    registered = {(e.system, e.name) for e in controllers.pairs()}
    out: list[ParkingCase] = []

    def add(system: str, controller: str, starts: list[tuple[str, dict | None]], t_final: float):
        if (system, controller) not in registered:
            return
        for case, params in starts:
            if case == "parallel":
                out.append(_case(system, controller, "parallel", t_final, params or {},
                                 scenarios.parking_cases(system)["parallel"]))
            else:
                out.append(_case(system, controller, case, t_final, params))

    # fwd_car: ch2-fig2.9 is itself the parallel start (0, 0, 0.5, 0), so it is not repeated.
    add("unicycle", "guiding", [("ch2-fig2.1", None), ("parallel", None)], 60.0)
    add("unicycle", "guiding-general", [("ch3-5step", None), ("parallel", None)], 60.0)
    add("unicycle", "interception", [("ch4-fig4.7", None), ("parallel", None)], 60.0)
    add("fwd_car", "guiding", [("ch2-fig2.5", None), ("parallel", {})], 200.0)
    add("fwd_car", "guiding-parallel", [("ch2-fig2.9", None)], 60.0)
    add("fwd_car", "interception", [("ch2-fig2.9", {})], 60.0)
    trailer = [("ch3-trailer-arbitrary", None), ("ch3-trailer-park-up", None),
               ("ch3-trailer-park-down", None), ("parallel", {})]
    # The trailer's periods are re-timed to what its drive can follow (2.7-4.5 s each,
    # combined.TRAILER_SAMPLED); the ideal run itself takes 78-106 s.
    add("trailer_robot", "guiding", trailer, 400.0)
    add("trailer_robot", "interception", [("ch4-trailer", {}), ("parallel", {})], 90.0)
    add("fire_truck", "guiding", [("ch3-fig3.23", None), ("parallel", {})], 90.0)
    add("fire_truck", "guiding-extended", [("ch3-fig3.48", None), ("parallel", {})], 90.0)
    add("fire_truck", "interception", [("ch3-fig3.23", {}), ("parallel", {})], 90.0)
    return out


def _fmt_errors(r: ParkingResult) -> str:
    return ", ".join(f"{v:+.2f}" for v in r.errors.values())


def markdown(rows: list[tuple[ParkingCase, ParkingResult, ParkingResult]]) -> str:
    """The doc table: one line per (pair, start), physics next to the ideal model."""
    head = ("| vehicle | controller | start | physics status | t [s] | final error (state order; "
            "cm / deg) | within 2 cm, 1 deg | lat. slip max / rms [mm/s] | ideal status | "
            "ideal t [s] | ideal max error cm / deg |")
    lines = [head, "|" + "---|" * 11]
    for c, p, k in rows:
        lines.append(
            f"| {c.system} | {c.controller} | {c.case} | {p.status} | {p.t_end:.1f} | "
            f"{_fmt_errors(p)} | {'yes' if p.within else 'NO'} | "
            f"{p.max_lateral_slip:.1f} / {p.rms_lateral_slip:.2f} | {k.status} | {k.t_end:.1f} | "
            f"{k.worst('cm'):.1e} / {k.worst('deg'):.1e} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="SYSTEM or SYSTEM/CONTROLLER")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-ideal", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for c in cases():
        key = f"{c.system}/{c.controller}"
        if args.only and not (key == args.only or c.system == args.only):
            continue
        p = run(c, "mujoco")
        k = p if args.no_ideal else run(c, "kinematic")
        rows.append((c, p, k))
        if args.json:
            print(json.dumps({"case": asdict(c), "physics": asdict(p), "ideal": asdict(k)}))
        else:
            print(f"{c.label}: {p.status} t={p.t_end:.1f} [{_fmt_errors(p)}] within={p.within} "
                  f"cpu={p.cpu:.1f}s | ideal {k.status} t={k.t_end:.1f}", flush=True)
    if not args.json:
        print()
        print(markdown(rows))


if __name__ == "__main__":
    main()
