"""The shortest parallel-parking slot, or the narrowest perpendicular bay, a controller parks
in without touching (``nhpark slot``).

For a vehicle and a controller, :func:`shortest_slot` bisects the slot length of the ``slot``
scene (``envs.scenes``) between the vehicle's own length (no slot can be shorter) and three
times it, from the parallel start beside the slot (``scenarios.parking_cases``): a length
*succeeds* when the run converges without touching an obstacle. With ``scene="bay"`` it
bisects the bay's width the same way, between the vehicle's width and three times it, from the
bay start in the aisle (case ``bay``). Bisection assumes that a controller that parks in a
slot parks in every longer one; every tried size is kept, so a violation shows in the table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import mujoco

import controllers
import envs
from envs.trajectory import DEFAULT_TOL
from envs.model import ASSETS
from envs.scenes import collision_geoms, footprint
from envs.vehicles import VEHICLES, vehicle_class
from experiments import scenarios

__all__ = ["SCENE_SIZES", "SlotTrial", "SlotResult", "vehicle_length", "vehicle_width",
           "shortest_slot", "add_slot_parser"]

DEFAULT_HORIZON = {"unicycle": 60.0, "fwd_car": 120.0, "trailer_robot": 400.0,
                   "fire_truck": 150.0}
"""Horizon of one trial [s] (as the robustness acceptance uses per vehicle)."""

SCENE_SIZES = {"slot": ("length", "parallel"), "bay": ("width", "bay")}
"""Per scene: the scene option that is bisected and the start of the trials."""


@dataclass(frozen=True)
class SlotTrial:
    """One run in a slot of ``length`` [m] (a bay: its width)."""

    length: float
    status: str
    collisions: int
    min_clearance: float
    t_end: float

    @property
    def parked(self) -> bool:
        return self.status == "converged" and self.collisions == 0


@dataclass
class SlotResult:
    """The bisection of one controller: the shortest length that succeeded (``None`` if not
    even ``3 x vehicle_length``), the vehicle's length and every trial, in the order run."""

    system: str
    controller: str
    vehicle_length: float
    shortest: float | None
    resolution: float
    trials: list[SlotTrial] = field(default_factory=list)
    scene: str = "slot"
    vehicle_width: float | None = None

    @property
    def size(self) -> float:
        """The vehicle's dimension the scene is measured in (length of a slot, width of a
        bay)."""
        return self.vehicle_length if self.scene == "slot" else self.vehicle_width


def _footprint(system: str) -> tuple[float, float, float, float]:
    cls = vehicle_class(system)
    spec = mujoco.MjSpec.from_file(str(ASSETS / cls.scene))
    return footprint(spec, collision_geoms(spec, [cls.root_body]))


def vehicle_length(system: str) -> float:
    """Length [m] of the vehicle's footprint (its collision geometry at the set point)."""
    x0, x1, _, _ = _footprint(system)
    return x1 - x0


def vehicle_width(system: str) -> float:
    """Width [m] of the vehicle's footprint."""
    _, _, y0, y1 = _footprint(system)
    return y1 - y0


def _trial(system: str, controller: str, size: float, t_final: float,
           scene: str = "slot") -> SlotTrial:
    option, case = SCENE_SIZES[scene]
    env = envs.make(system, "mujoco", scene=scene, **{option: size})
    ctrl = controllers.make(env, controller)
    tr = env.rollout(ctrl, scenarios.parking_cases(system)[case], t_final,
                     tol=DEFAULT_TOL["mujoco"])
    s = tr.meta["scene"]
    return SlotTrial(length=size, status=tr.status, collisions=int(s["collisions"]),
                     min_clearance=float(s["min_clearance"]), t_end=float(tr.t_final))


def shortest_slot(system: str, controller: str, resolution: float = 0.02,
                  t_final: float | None = None, scene: str = "slot") -> SlotResult:
    """Bisect the slot length, or the bay width with ``scene="bay"`` (see module), to
    ``resolution`` [m]."""
    if scene not in SCENE_SIZES:
        raise ValueError(f"unknown scene {scene!r}; valid: {', '.join(SCENE_SIZES)}")
    if SCENE_SIZES[scene][1] not in scenarios.parking_cases(system):
        raise ValueError(f"{system!r} has no {SCENE_SIZES[scene][1]} start (outside its "
                         f"model's domain)")
    if system not in VEHICLES:
        raise ValueError(f"no MuJoCo vehicle for system {system!r}; valid: {', '.join(VEHICLES)}")
    valid = [e.name for e in controllers.pairs() if e.system == system]
    if controller not in valid:
        raise ValueError(f"unknown controller {controller!r} for {system!r}; valid: "
                         f"{', '.join(valid)}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive length [m], got {resolution!r}")
    horizon = t_final if t_final is not None else DEFAULT_HORIZON[system]
    result = SlotResult(system, controller, vehicle_length(system), None, resolution,
                        scene=scene, vehicle_width=vehicle_width(system))
    lo, hi = result.size, 3.0 * result.size
    top = _trial(system, controller, hi, horizon, scene)
    result.trials.append(top)
    if not top.parked:
        return result
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        trial = _trial(system, controller, mid, horizon, scene)
        result.trials.append(trial)
        if trial.parked:
            hi = mid
        else:
            lo = mid
    result.shortest = hi
    return result


def markdown(results: Sequence[SlotResult]) -> str:
    """The docs table: one line per controller (the scene of the first result)."""
    scene = results[0].scene if results else "slot"
    dim, what = ("length", "shortest slot") if scene == "slot" else ("width", "narrowest bay")
    lines = [f"| vehicle | controller | vehicle {dim} [m] | {what} [m] | / vehicle {dim} "
             f"| trials ({dim}: status, touches) |", "|---|---|---|---|---|---|"]
    for r in results:
        shortest = f"{r.shortest:.3f}" if r.shortest is not None else f"> 3 {dim}s"
        ratio = f"{r.shortest / r.size:.2f}" if r.shortest is not None else "—"
        trials = "; ".join(f"{t.length:.3f}: {t.status}, {t.collisions}" for t in r.trials)
        lines.append(f"| {r.system} | {r.controller} | {r.size:.3f} | {shortest} | "
                     f"{ratio} | {trials} |")
    return "\n".join(lines)


def cmd_slot(args: argparse.Namespace) -> int:
    """``nhpark slot``: exit 0, or 2 with one line on bad input."""
    error = _check_args(args)
    if error:
        print(f"nhpark: error: {error}", file=sys.stderr)
        return 2
    valid = [e.name for e in controllers.pairs() if e.system == args.system]
    names = args.controller.split(",") if args.controller else valid
    results = []
    for name in names:
        r = shortest_slot(args.system, name, args.resolution, args.t_final, args.scene)
        results.append(r)
        if not args.json:
            dim = "length" if r.scene == "slot" else "width"
            what = "shortest slot" if r.scene == "slot" else "narrowest bay"
            shortest = (f"{r.shortest:.3f} m" if r.shortest is not None
                        else f"none up to 3 {dim}s")
            print(f"{r.system} / {name}: {what} {shortest} (vehicle {dim} {r.size:.3f} m, "
                  f"{len(r.trials)} runs)", flush=True)
    if args.json:
        print(json.dumps([asdict(r) for r in results], indent=2))
    else:
        print()
        print(markdown(results))
    return 0


def _check_args(args: argparse.Namespace) -> str | None:
    if args.system not in VEHICLES:
        return f"no MuJoCo vehicle for system {args.system!r}; valid: {', '.join(VEHICLES)}"
    valid = [e.name for e in controllers.pairs() if e.system == args.system]
    for name in (args.controller.split(",") if args.controller else []):
        if name not in valid:
            return f"unknown controller {name!r} for {args.system!r}; valid: {', '.join(valid)}"
    if not (math.isfinite(args.resolution) and args.resolution > 0):
        return f"--resolution must be a positive length [m], got {args.resolution}"
    start = SCENE_SIZES[args.scene][1]
    if start not in scenarios.parking_cases(args.system):
        have = [v for v in VEHICLES if start in scenarios.parking_cases(v)]
        return (f"{args.system!r} has no {start} start (outside its model's domain); "
                f"valid for --scene {args.scene}: {', '.join(have)}")
    if args.t_final is not None and not (math.isfinite(args.t_final) and args.t_final > 0):
        return f"--t-final must be a positive number of seconds, got {args.t_final}"
    return None


def add_slot_parser(sub: Any) -> None:
    p = sub.add_parser("slot", help="the shortest parallel-parking slot (or narrowest bay) each "
                                    "controller parks in without touching (bisection, MuJoCo)")
    p.add_argument("--system", required=True, help="a vehicle")
    p.add_argument("--controller", help="comma-separated controllers (default: every one "
                                        "registered for the vehicle)")
    p.add_argument("--resolution", type=float, default=0.02, help="bisection stops at this "
                                                                   "length [m] (default 0.02)")
    p.add_argument("--t-final", type=float, dest="t_final", default=None,
                   help="horizon of each run [s] (default per vehicle)")
    p.add_argument("--scene", choices=tuple(SCENE_SIZES), default="slot",
                   help="slot: the length of a parallel slot (default); bay: the width of a "
                        "perpendicular bay, from the bay start in the aisle")
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.set_defaults(func=cmd_slot)
