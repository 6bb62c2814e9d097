"""The world around a MuJoCo vehicle: a slope, a patch of ice, rough ground, and a push.

The arena of every scene is a flat plane of uniform friction. These options of the physics
backend (``envs.make(vehicle, "mujoco", slope_pitch=5, ...)``, ``--env-option`` on the CLI)
change it; every option is a scalar, so that scenario files, sweeps and perturbation draws can
set them one by one.

Slope (``slope_pitch``, ``slope_roll`` [deg])
    The ground rises by ``pitch`` along +x and by ``roll`` along +y. It is modelled by turning
    gravity instead of the plane: on an unbounded plane the two are the same physics, and the
    state (read in the plane's frame) is what a vehicle on the slope measures. Gravity in the
    plane's frame is ``g (-sin p, -cos p sin r, -cos p cos r)``. At most
    :data:`SLOPE_LIMIT` degrees each (the wheels' friction, 1.0, holds a vehicle up to 45 deg;
    the drive torques of the models are sized for gentle ramps).
Ice (``ice_x``, ``ice_y``, ``ice_length``, ``ice_width`` [m], ``ice_friction``)
    A rectangle of low friction centred at ``(ice_x, ice_y)``, ``ice_length`` along x and
    ``ice_width`` along y: a 1 mm sheet on the floor whose contacts use its own friction (geom
    priority above the wheels'). ``ice_length = 0`` (the default): no patch.
Rough ground (``rough_rms`` [m], ``rough_correlation`` [m], ``rough_seed``)
    A height field replaces the floor: a Gaussian random surface of RMS height ``rough_rms``
    with a Gaussian correlation of length ``rough_correlation``, drawn from ``rough_seed`` on a
    :data:`ROUGH_EXTENT` m square grid of :data:`ROUGH_CELL` m cells, its mean at z = 0.
Push (``push_force`` [N], ``push_direction`` [deg], ``push_time``, ``push_duration`` [s])
    A horizontal force on the vehicle's root body, in the world frame at ``push_direction``
    from +x, during ``[push_time, push_time + push_duration)`` (an impulse of
    ``push_force * push_duration``); the rollout records it as the ``push_force`` channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, Mapping

import mujoco
import numpy as np

__all__ = ["TERRAIN_OPTIONS", "PUSH_OPTIONS", "SLOPE_LIMIT", "Terrain", "Push"]

SLOPE_LIMIT = 20.0
"""Largest slope pitch or roll [deg]."""

ROUGH_EXTENT = 16.0
"""Side of the rough ground's square, centred on the origin [m]."""

ROUGH_CELL = 0.04
"""Grid spacing of the rough ground [m]."""

ROUGH_RMS_LIMIT = 0.03
"""Largest RMS height of rough ground [m] (a fifth of the wheel radius)."""


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Terrain:
    """The ground of a scene (see module); the defaults are the flat, uniform arena."""

    slope_pitch: float = 0.0
    slope_roll: float = 0.0
    ice_x: float = 0.0
    ice_y: float = 0.0
    ice_length: float = 0.0
    ice_width: float = 0.0
    ice_friction: float = 0.1
    rough_rms: float = 0.0
    rough_correlation: float = 0.3
    rough_seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(f.name, getattr(self, f.name))
        for name in ("slope_pitch", "slope_roll"):
            if abs(getattr(self, name)) > SLOPE_LIMIT:
                raise ValueError(f"{name} must be within +-{SLOPE_LIMIT:g} deg, got "
                                 f"{getattr(self, name)!r}")
        for name in ("ice_length", "ice_width"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 m, got {getattr(self, name)!r}")
        if not 0.0 < self.ice_friction <= 1.0:
            raise ValueError(f"ice_friction must be in (0, 1], got {self.ice_friction!r}")
        if not 0.0 <= self.rough_rms <= ROUGH_RMS_LIMIT:
            raise ValueError(f"rough_rms must be in [0, {ROUGH_RMS_LIMIT:g}] m, got "
                             f"{self.rough_rms!r}")
        if not ROUGH_CELL <= self.rough_correlation <= ROUGH_EXTENT / 4:
            raise ValueError(f"rough_correlation must be in [{ROUGH_CELL:g}, "
                             f"{ROUGH_EXTENT / 4:g}] m, got {self.rough_correlation!r}")

    @classmethod
    def of(cls, options: Mapping[str, Any]) -> "Terrain":
        return cls(**{k: options[k] for k in TERRAIN_OPTIONS if k in options})

    @property
    def has_ice(self) -> bool:
        return self.ice_length > 0 and self.ice_width > 0

    @property
    def ground_half_width(self) -> float:
        """Half-width [m] of the square of ground that carries a vehicle: the rough ground's
        height field is :data:`ROUGH_EXTENT` m wide and ends there (a vehicle beyond it falls);
        the flat plane is unbounded."""
        return ROUGH_EXTENT / 2 if self.rough_rms > 0 else math.inf

    @property
    def changes_scene(self) -> bool:
        """Whether the scene needs new geometry (ice, rough ground) before compiling."""
        return self.has_ice or self.rough_rms > 0

    def gravity(self, g: float) -> np.ndarray:
        """Gravity in the plane's frame for a slope of ``slope_pitch``, ``slope_roll``."""
        p, r = math.radians(self.slope_pitch), math.radians(self.slope_roll)
        return g * np.array([-math.sin(p), -math.cos(p) * math.sin(r),
                             -math.cos(p) * math.cos(r)])

    def heights(self) -> np.ndarray:
        """(n, n) rough-ground heights [m], mean 0 and RMS ``rough_rms`` (Gaussian white noise
        smoothed by a Gaussian kernel of the correlation length, in Fourier space); read-only,
        computed once per process for the same parameters (:func:`_rough_heights`)."""
        return _rough_heights(float(self.rough_rms), float(self.rough_correlation),
                              int(self.rough_seed))

    def edit(self, spec: mujoco.MjSpec) -> None:
        """Add the ice sheet and the rough ground to a scene's spec (before compiling)."""
        floor = spec.geom("floor")
        if self.has_ice:
            spec.worldbody.add_geom(
                name="ice", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[self.ice_length / 2, self.ice_width / 2, 0.0005],
                pos=[self.ice_x, self.ice_y, 0.0005], contype=1, conaffinity=0, condim=3,
                friction=[self.ice_friction, 0.005, 0.0001], priority=2,
                solref=list(floor.solref), rgba=[0.75, 0.9, 1.0, 0.8], group=0)
        if self.rough_rms > 0:
            h = self.heights()
            lo, hi = float(h.min()), float(h.max())
            span = max(hi - lo, 1e-9)
            field = spec.add_hfield(name="rough", nrow=h.shape[0], ncol=h.shape[1],
                                    size=[ROUGH_EXTENT / 2, ROUGH_EXTENT / 2, span, 0.05])
            field.userdata = ((h - lo) / span).ravel().tolist()
            floor.type = mujoco.mjtGeom.mjGEOM_HFIELD
            floor.hfieldname = "rough"
            floor.pos = [0.0, 0.0, lo]

    def apply(self, model: mujoco.MjModel) -> None:
        """Turn gravity for the slope (on the compiled model)."""
        if self.slope_pitch or self.slope_roll:
            model.opt.gravity[:] = self.gravity(float(np.linalg.norm(model.opt.gravity)))

    def ground_height(self, x: float, y: float) -> float:
        """Height of the ground at ``(x, y)`` (0 on flat ground; bilinear on rough ground)."""
        if self.rough_rms <= 0:
            return 0.0
        h = self.heights()
        u = (x + ROUGH_EXTENT / 2) / ROUGH_CELL
        v = (y + ROUGH_EXTENT / 2) / ROUGH_CELL
        n = h.shape[0] - 1
        i, j = min(max(int(u), 0), n - 1), min(max(int(v), 0), n - 1)
        a, b = min(max(u - i, 0.0), 1.0), min(max(v - j, 0.0), 1.0)
        # MuJoCo's height field rows run along y and columns along x
        return float((1 - a) * (1 - b) * h[j, i] + a * (1 - b) * h[j, i + 1]
                     + (1 - a) * b * h[j + 1, i] + a * b * h[j + 1, i + 1])

@lru_cache(maxsize=8)
def _rough_heights(rms: float, correlation: float, seed: int) -> np.ndarray:
    """The heights of :meth:`Terrain.heights`, a pure function of its parameters (a sweep's
    runs compile their scene again, and the FFTs of the grid are most of that)."""
    n = int(round(ROUGH_EXTENT / ROUGH_CELL)) + 1
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((n, n))
    k = np.fft.fftfreq(n, d=ROUGH_CELL) * 2.0 * math.pi
    kx, ky = np.meshgrid(k, k, indexing="ij")
    # a Gaussian correlation exp(-d^2 / l^2) has spectrum ~ exp(-k^2 l^2 / 4)
    filt = np.exp(-(kx ** 2 + ky ** 2) * correlation ** 2 / 8.0)
    h = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    h -= h.mean()
    h = h * (rms / h.std())
    h.flags.writeable = False
    return h


TERRAIN_OPTIONS = tuple(f.name for f in fields(Terrain))
"""The terrain options of the physics backend's model."""


@dataclass(frozen=True)
class Push:
    """A horizontal force on the root body during a time window (see module)."""

    push_force: float = 0.0
    push_direction: float = 0.0
    push_time: float = 0.0
    push_duration: float = 0.2

    def __post_init__(self) -> None:
        for f in fields(self):
            _finite(f.name, getattr(self, f.name))
        if self.push_force < 0:
            raise ValueError(f"push_force must be >= 0 N (the direction gives its sense), got "
                             f"{self.push_force!r}")
        if self.push_time < 0 or self.push_duration <= 0:
            raise ValueError(f"need push_time >= 0 s and push_duration > 0 s, got "
                             f"{self.push_time!r}, {self.push_duration!r}")

    @classmethod
    def of(cls, options: Mapping[str, Any]) -> "Push | None":
        given = {k: options[k] for k in PUSH_OPTIONS if k in options and options[k] is not None}
        push = cls(**given)
        return push if push.push_force > 0 else None

    def force(self, t: float) -> tuple[float, float]:
        """The force ``(fx, fy)`` [N] at time ``t``."""
        if self.push_time <= t < self.push_time + self.push_duration - 1e-12:
            a = math.radians(self.push_direction)
            return self.push_force * math.cos(a), self.push_force * math.sin(a)
        return 0.0, 0.0


PUSH_OPTIONS = tuple(f.name for f in fields(Push))
"""The push options of the physics backend's environment."""
