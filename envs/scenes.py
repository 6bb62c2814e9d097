"""Parking scenes: obstacles around the set point, collisions and clearance.

The open arena has nothing to hit. The ``slot`` scene is the practical question of parallel
parking: a gap of length ``length`` between two parked vehicles, with a curb on the far side.
The ``bay`` scene is the one of perpendicular parking: a bay of width ``width`` between two
vehicles parked side by side, closed by a wall behind, entered from the aisle in front.

Geometry (``scene="slot"``, vehicle at its set point, every angle zero, facing +x; the
parallel-parking starts are beside the slot at ``y = +0.5``): the vehicle's *footprint* is the
axis-aligned box around its collision geometry there (chassis and trailer shells, wheels),
``[x0, x1] x [y0, y1]``. The slot is centred on the footprint along x; the parked vehicles are
boxes of the footprint's size, one ending at the slot's rear end and one starting at its front
end, at the footprint's y; the curb (a box 0.12 m high, 0.2 m wide, 40 m long) runs along x
with its face ``curb_gap`` to the right of the footprint (``y0 - curb_gap``).

Geometry of the bay (``scene="bay"``; the bay start, ``envs.episodes.bay_start``, is in the
aisle ``BAY_OFFSET`` ahead of the set point, heading along the aisle at +90 deg): the bay is
centred on the footprint across y, ``width`` wide (default: the footprint's width and 0.3 m on
each side); the parked vehicles are boxes of the footprint's size beside it, one on each side,
over the footprint's x; the wall (the curb's box, turned across) has its face ``curb_gap``
behind the footprint (``x0 - curb_gap``). The aisle, ``x > x1``, is open.

Collisions are real contacts: in a scene the vehicle's shells and wheels collide with the
obstacles (contype/conaffinity bit 2; the floor keeps bit 1), so a touch pushes back. Every
control tick the rollout counts new touches (``collisions``: a touch that was not there the
tick before) and the smallest distance between the vehicle's collision geometry and an
obstacle (``min_clearance``, ``mj_geomDistance``; negative while penetrating). A run that
touched an obstacle ends with status ``collision`` even if its final error is small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import mujoco
import numpy as np

__all__ = ["SCENES", "SCENE_OPTIONS", "Scene", "Obstacles"]

SCENES = ("open", "slot", "bay")
"""The parking scenes."""

SCENE_OPTIONS = ("scene", "length", "width", "curb_gap")
"""The scene options of the physics backend (``length`` of the slot, ``width`` of the bay,
``curb_gap`` of both)."""

_OBSTACLE_BIT = 2
_CURB_HEIGHT = 0.12
_CURB_WIDTH = 0.2
_PARKED_HEIGHT = 0.5
_MAX_DISTANCE = 1.0  # clearances beyond this are reported as this
_BAY_SIDE_GAP = 0.3  # default free width on each side of the vehicle in a bay [m]


@dataclass(frozen=True)
class Scene:
    """A parking scene (see module). ``length`` [m]: the slot's length (``None``: twice the
    footprint's length); ``width`` [m]: the bay's width (``None``: the footprint's width and
    0.3 m on each side); ``curb_gap`` [m]: from the footprint's right side to the curb (slot)
    or from its rear to the wall (bay)."""

    scene: str = "open"
    length: float | None = None
    curb_gap: float = 0.1
    width: float | None = None

    def __post_init__(self) -> None:
        if self.scene not in SCENES:
            raise ValueError(f"unknown scene {self.scene!r}; valid: {', '.join(SCENES)}")
        if self.length is not None and not (isinstance(self.length, (int, float))
                                            and math.isfinite(self.length) and self.length > 0):
            raise ValueError(f"slot length must be a positive number of metres, got "
                             f"{self.length!r}")
        if self.width is not None and not (isinstance(self.width, (int, float))
                                           and math.isfinite(self.width) and self.width > 0):
            raise ValueError(f"bay width must be a positive number of metres, got "
                             f"{self.width!r}")
        if not (isinstance(self.curb_gap, (int, float)) and math.isfinite(self.curb_gap)
                and self.curb_gap >= 0):
            raise ValueError(f"curb_gap must be >= 0 m, got {self.curb_gap!r}")

    @classmethod
    def of(cls, options: Mapping[str, Any]) -> "Scene":
        return cls(**{k: options[k] for k in SCENE_OPTIONS if k in options})

    @property
    def has_obstacles(self) -> bool:
        return self.scene != "open"

    def edit(self, spec: mujoco.MjSpec, vehicle_bodies: list[str]) -> None:
        """Make the vehicle's shells and wheels collide with obstacles and add the scene's
        obstacles (a spec of the scene, before compiling)."""
        geoms = collision_geoms(spec, vehicle_bodies)
        for g in geoms:
            g.conaffinity = g.conaffinity | _OBSTACLE_BIT
        x0, x1, y0, y1 = footprint(spec, geoms)
        xc, yc = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half_len, half_w = 0.5 * (x1 - x0), 0.5 * (y1 - y0)

        def box(name: str, cx: float, cy: float, hx: float, hy: float, hz: float) -> None:
            spec.worldbody.add_geom(
                name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz],
                pos=[cx, cy, hz], contype=_OBSTACLE_BIT, conaffinity=0, condim=3,
                rgba=[0.55, 0.55, 0.6, 1.0], group=0)

        if self.scene == "bay":
            width = self.width if self.width is not None else (y1 - y0) + 2 * _BAY_SIDE_GAP
            for name, side in (("parked_left", 1.0), ("parked_right", -1.0)):
                box(name, xc, yc + side * (0.5 * width + half_w), half_len, half_w,
                    _PARKED_HEIGHT / 2)
            box("wall", x0 - self.curb_gap - _CURB_WIDTH / 2, yc, _CURB_WIDTH / 2,
                0.5 * width + 2 * half_w, _CURB_HEIGHT / 2)
            return
        length = self.length if self.length is not None else 2.0 * (x1 - x0)
        box("parked_rear", xc - 0.5 * length - half_len, yc, half_len, half_w, _PARKED_HEIGHT / 2)
        box("parked_front", xc + 0.5 * length + half_len, yc, half_len, half_w, _PARKED_HEIGHT / 2)
        box("curb", xc, y0 - self.curb_gap - _CURB_WIDTH / 2, 20.0, _CURB_WIDTH / 2,
            _CURB_HEIGHT / 2)


def collision_geoms(spec: mujoco.MjSpec, bodies: list[str]) -> list[Any]:
    """The geoms that stand for the vehicle's outline: its body shells (boxes) and wheel
    visuals (cylinders) under ``bodies`` and their children."""
    out = []
    names = set()

    def walk(body: Any) -> None:
        for g in body.geoms:
            if g.type in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER) \
                    and g.name not in names and not g.name.startswith("heading_marker"):
                names.add(g.name)
                out.append(g)
        for child in body.bodies:
            walk(child)

    for b in bodies:
        walk(spec.body(b))
    return out


def footprint(spec: mujoco.MjSpec, geoms: list[Any]) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)``: the axis-aligned box around ``geoms`` at the scene's reference
    configuration (the set point)."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for g in geoms:
        gid = model.geom(g.name).id
        center = model.geom_aabb[gid, :3]
        half = model.geom_aabb[gid, 3:]
        R = data.geom_xmat[gid].reshape(3, 3)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        world = data.geom_xpos[gid] + (center + corners * half) @ R.T
        lo = np.minimum(lo, world[:, :2].min(axis=0))
        hi = np.maximum(hi, world[:, :2].max(axis=0))
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


class Obstacles:
    """Per-tick collision count and clearance of a compiled scene (see module)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.obstacles = [g for g in range(model.ngeom)
                          if model.geom_contype[g] & _OBSTACLE_BIT and model.geom_bodyid[g] == 0]
        self.vehicle = [g for g in range(model.ngeom)
                        if model.geom_conaffinity[g] & _OBSTACLE_BIT and model.geom_bodyid[g] != 0]
        self._obstacle_set = set(self.obstacles)
        self._vehicle_set = set(self.vehicle)
        self.reset()

    def reset(self) -> None:
        self.collisions = 0
        self.min_clearance = _MAX_DISTANCE
        self.first_touch: tuple[float, str] | None = None
        self._touching: set[tuple[int, int]] = set()
        self._fromto = np.zeros(6)

    def update(self, t: float, data: mujoco.MjData) -> None:
        """Count new touches and update the clearance after a control tick."""
        touching = set()
        for k in range(data.ncon):
            c = data.contact[k]
            a, b = int(c.geom1), int(c.geom2)
            if a in self._obstacle_set and b in self._vehicle_set:
                touching.add((b, a))
            elif b in self._obstacle_set and a in self._vehicle_set:
                touching.add((a, b))
        new = touching - self._touching
        if new:
            self.collisions += len(new)
            if self.first_touch is None:
                g, o = min(new)
                self.first_touch = (t, f"{self.model.geom(g).name} touched "
                                       f"{self.model.geom(o).name}")
        self._touching = touching
        m = self.model
        best = self.min_clearance
        for g in self.vehicle:
            for o in self.obstacles:
                d = mujoco.mj_geomDistance(m, data, g, o, _MAX_DISTANCE, self._fromto)
                if d < best:
                    best = d
        self.min_clearance = best

    def summary(self) -> dict[str, Any]:
        return {"collisions": self.collisions, "min_clearance": float(self.min_clearance),
                "first_touch": None if self.first_touch is None else
                {"t": self.first_touch[0], "what": self.first_touch[1]}}
