"""Perturbation families: seeded distributions over what the ideal model leaves out.

The thesis' controllers (Rehman 1997, Chapters 2-4) are designed for the drift-free kinematic
model ``x' = G(x) u`` (docs/thesis/README.md): wheels roll without slipping, inputs act at once and
exactly, and the state is known. A perturbation family draws, from an explicit seed, one way in
which a run departs from that model, and returns a :class:`Perturbation` whose ``record`` is a
JSON-ready dict of exactly what the run got — the record alone rebuilds the perturbation
(:meth:`Perturbation.from_record`), so a row of a sweep table can be re-run by itself.

The families live in this module of their own (not in ``experiments/scenarios.py``, which
names the starts): a scenario says *what* to park, a perturbation says *how the world differs*.

Families (``moderate`` / ``max`` strength, the magnitudes 0.5 and 1 of the magnitude axis
:func:`ranges_at`, documented in physical units in docs/robustness/atlas.md; uniform draws
unless said otherwise):

============== ========================================================== ==================
family          what is drawn                                              where it acts
============== ========================================================== ==================
none            nothing (the nominal model)                                —
friction        one factor on every wheel's sliding friction               MjModel geom_friction
                (x0.6…x1.2 / x0.3…x1.5)
wheel_friction  an independent factor per wheel (same ranges)              MjModel geom_friction
mass            per chassis / trailer body: a mass factor and an           MjModel body_mass,
                inertia factor (±15 % / ±30 %)                             body_inertia
wheel_radius    per wheel: true radius / nominal radius (±1.5 % / ±3 %)    MjModel geom_size,
                (the vehicle's wheel-rate mapping keeps the nominal one;    body_pos
                the wheel's centre moves with it, the contact stays)
actuator        per input: gain (±10 % / ±20 %) and first-order lag        loop (input filter)
                time constant (0…25 ms / 0…50 ms); on MuJoCo also the      + MjModel actuator
                drive and steering servo gains (same ± range)              gainprm/biasprm
delay           control delay in control periods (0…1 / 0…2)               loop (input delay)
noise           Gaussian noise on the measured state: positions σ          loop (measurement)
                2.5 mm / 5 mm, angles σ 0.25° / 0.5°
initial         offset of the start: positions ±5 cm / ±10 cm,             the scenario's x0
                angles ±2.5° / ±5° (redrawn until inside the domain)
steering        the steering servo: slew rate and torque limit (5 rad/s,   the physics backend's
                10 N m / 2.5 rad/s, 5 N m at the least)                    steer_slew_rate, ..._torque_limit
sensing         the controller sees an EKF estimate (envs.sensing): fixes  sensing, sensors
                σ 2 cm, 1°, every 0.2 s, 0.1 s late, gyro bias σ 1e-3
                rad/s / twice each
slope           pitch and roll of the ground ±5° / ±10°                    slope_pitch, slope_roll
rough           rough ground of RMS 5 mm / 1 cm (correlation 0.3 m)        rough_rms, ...
ice             a 1.5 m square of friction 0.5 / 0.2 on the parking path   ice_x, ..., ice_friction
push            a 0.2 s push, drawn time and direction, of a velocity      push_force, ...
                change 0.5 m/s / 1 m/s of the free vehicle
all             every family above at once (on the kinematic backend,     all of the above
                the loop-level and initial ones)
============== ========================================================== ==================

Model changes go through the options of ``envs.vehicle_env.make`` (``friction_scale``,
``wheel_friction``, ``body_mass_scale``, ``drive_gain_scale``, ``steer_gain_scale``) and, for
what it has no option for (inertia separately from mass, the wheel radius), through the
compiled ``MjModel`` fields of the built environment (:meth:`Perturbation.apply_to_env`);
the MJCF files are never touched. Loop-level changes (lag, gain, delay, noise) wrap the
controller (:class:`PerturbedLoop`); they make the loop *sampled* at the control period,
which on the kinematic backend replaces the strategy's exact switching surfaces by sampling.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from envs.control import CONTROL_TIMESTEP, Controller
from envs.drift_free import DriftFreeSystem
# The loop wrapper of the loop families, re-exported: the families' users import it from here.
from experiments.perturbed_loop import PerturbedLoop
from experiments.perturbation_ranges import (
    FAMILIES,
    LOOP_FAMILIES,
    MAGNITUDE_LIMITS,
    MODEL_FAMILIES,
    RANGES,
    STRENGTH_MAGNITUDES,
    STRENGTHS,
    WORLD_FAMILIES,
    PerturbationError,
    families_for,
    magnitude_limit,
    magnitude_of,
    ranges_at,
)

if TYPE_CHECKING:
    from experiments.scenarios import Scenario

__all__ = [
    "FAMILIES",
    "STRENGTHS",
    "MODEL_FAMILIES",
    "LOOP_FAMILIES",
    "WORLD_FAMILIES",
    "RANGES",
    "STRENGTH_MAGNITUDES",
    "MAGNITUDE_LIMITS",
    "PerturbationError",
    "magnitude_of",
    "magnitude_limit",
    "ranges_at",
    "Perturbation",
    "PerturbedLoop",
    "run_seed",
    "sample",
    "families_for",
    "check",
]

_MAX_INITIAL_DRAWS = 1000


def run_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed of run ``index`` of a sweep seeded with ``seed``: child ``index`` of
    ``SeedSequence(seed)`` (what ``SeedSequence(seed).spawn(n)[index]`` gives for any
    ``n > index``), so a run's draws do not depend on the sweep size, the number of workers
    or the order in which runs finish."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise PerturbationError(f"seed must be a non-negative integer, got {seed!r}")
    if not isinstance(index, (int, np.integer)) or index < 0:
        raise PerturbationError(f"run index must be a non-negative integer, got {index!r}")
    return np.random.SeedSequence(int(seed), spawn_key=(int(index),))


# -- vehicle facts the model families need ------------------------------------------------


@dataclass(frozen=True)
class _VehicleFacts:
    wheels: tuple[str, ...]
    bodies: tuple[str, ...]  # chassis and trailer bodies (mass family)
    wheel_friction: Mapping[str, float]  # nominal sliding friction per wheel
    has_steering: bool
    steer_states: tuple[int, ...]
    steering_limit: float
    mass: float  # total [kg] (the push family)


def _vehicle_facts(system: str) -> _VehicleFacts:
    from envs import physics
    from envs.vehicles import vehicle_class

    cls = vehicle_class(system)
    model = physics.load_model(system)
    mu = {w: float(model.geom_friction[model.geom(f"{w}_collision").id, 0]) for w in cls.wheels}
    bodies = tuple(b for b in cls.pose_bodies if "wheel" not in b and "caster" not in b)
    return _VehicleFacts(tuple(cls.wheels), bodies, mu, bool(cls.steer_joints),
                         tuple(cls.steer_states), float(cls.steering_limit),
                         float(np.sum(model.body_mass)))


# -- the perturbation of one run -----------------------------------------------------------


@dataclass(frozen=True)
class Perturbation:
    """What one run gets; built from its ``record`` (JSON-ready, see the module table).

    Record keys (present only for the families drawn): ``family``, ``strength``,
    ``friction_scale``, ``wheel_friction_scale`` / ``wheel_friction`` (factor / absolute μ per
    wheel), ``body_mass_scale`` / ``body_inertia_scale`` (per body), ``wheel_radius_scale``
    (per wheel), ``input_gain`` / ``input_lag`` [s] (per input), ``drive_gain_scale`` /
    ``steer_gain_scale``, ``delay_periods``, ``noise_position_sigma`` [m] /
    ``noise_angle_sigma`` [rad] / ``noise_seed``, ``x0_offset`` / ``x0``.
    """

    record: Mapping[str, Any] = field(default_factory=lambda: {"family": "none"})

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> "Perturbation":
        """The perturbation a record describes (the inverse of ``.record``)."""
        family = record.get("family")
        if family not in FAMILIES:
            raise PerturbationError(f"unknown family {family!r}; valid: {', '.join(FAMILIES)}")
        return cls(dict(record))

    @property
    def family(self) -> str:
        return str(self.record["family"])

    # model level --------------------------------------------------------------------------
    @property
    def changes_model(self) -> bool:
        return any(k in self.record for k in (
            "friction_scale", "wheel_friction", "body_mass_scale", "wheel_radius_scale",
            "drive_gain_scale", "steer_gain_scale", *_WORLD_OPTIONS))

    def env_options(self) -> dict[str, Any]:
        """Options for ``envs.make(system, "mujoco", **options)`` (model changes that the
        physics environment exposes)."""
        r = self.record
        out: dict[str, Any] = {}
        if "friction_scale" in r:
            out["friction_scale"] = float(r["friction_scale"])
        if "wheel_friction" in r:
            out["wheel_friction"] = {w: float(v) for w, v in r["wheel_friction"].items()}
        if "body_mass_scale" in r:
            out["body_mass_scale"] = {b: float(v) for b, v in r["body_mass_scale"].items()}
        if "drive_gain_scale" in r:
            out["drive_gain_scale"] = float(r["drive_gain_scale"])
        if "steer_gain_scale" in r:
            out["steer_gain_scale"] = float(r["steer_gain_scale"])
        for key in _WORLD_OPTIONS:
            if key in r:
                out[key] = dict(r[key]) if isinstance(r[key], Mapping) else r[key]
        return out

    def apply_to_env(self, env: Any) -> None:
        """Model changes that ``envs.physics`` has no option for, written into the compiled
        ``MjModel`` of a built MuJoCo environment (``env.physics.model.ptr``):

        * inertia separately from mass: ``body_mass_scale`` already scaled a body's inertia by
          its mass factor, so it is multiplied by ``inertia / mass`` factor here;
        * the true radius of each wheel's collision sphere (``geom_size``, ``geom_rbound``)
          while the vehicle keeps mapping wheel rates with the nominal radius it read at
          construction — a calibration error of the wheel radius. The wheel's centre moves
          up by the change of radius (``body_pos`` of the wheel's body), so that its contact
          stays at the nominal height: the chassis stays level and every wheel keeps its
          load, as a sprung vehicle's suspension does (the MuJoCo vehicles have none, and a
          rigid chassis on wheels of unequal radii rests on three of them, which lifts a
          driven wheel off the floor). Its touch site grows with it, so that it still
          encloses the contact.

        ``mj_setConst`` then recomputes the quantities derived from masses and inertias.
        """
        r = self.record
        if not any(k in r for k in ("body_inertia_scale", "wheel_radius_scale")):
            return
        if getattr(env, "backend", None) != "mujoco":
            raise PerturbationError(f"family {self.family!r} changes the MuJoCo model; "
                                    f"the environment is {getattr(env, 'backend', env)!r}")
        import mujoco

        model = env.physics.model.ptr
        data = env.physics.data.ptr
        mass_scale = r.get("body_mass_scale", {})
        for body, inertia in r.get("body_inertia_scale", {}).items():
            bid = model.body(body).id
            model.body_inertia[bid] *= float(inertia) / float(mass_scale.get(body, 1.0))
        for wheel, scale in r.get("wheel_radius_scale", {}).items():
            collision = model.geom(f"{wheel}_collision").id
            lift = (float(scale) - 1.0) * float(model.geom_size[collision, 0])
            model.body_pos[model.geom_bodyid[collision], 2] += lift
            for suffix in ("_collision", "_visual"):
                try:
                    gid = model.geom(f"{wheel}{suffix}").id
                except KeyError:
                    continue
                model.geom_size[gid, 0] *= float(scale)
                model.geom_rbound[gid] *= float(scale)
            try:
                model.site_size[model.site(f"{wheel}_touch").id, 0] *= float(scale)
            except KeyError:
                pass
        mujoco.mj_setConst(model, data)

    # loop level ---------------------------------------------------------------------------
    @property
    def changes_loop(self) -> bool:
        return any(k in self.record for k in ("input_gain", "input_lag", "delay_periods",
                                              "noise_position_sigma"))

    def wrap(self, controller: Controller, system: DriftFreeSystem,
             control_timestep: float) -> Controller:
        """The controller as the perturbed loop sees it (unchanged without loop changes)."""
        if not self.changes_loop:
            return controller
        r = self.record
        noise = None
        if "noise_position_sigma" in r:
            noise = (float(r["noise_position_sigma"]), float(r["noise_angle_sigma"]),
                     int(r["noise_seed"]))
        return PerturbedLoop(
            controller, system, control_timestep,
            gain=r.get("input_gain"), lag=r.get("input_lag"),
            delay=float(r.get("delay_periods", 0.0)), noise=noise)

    # start --------------------------------------------------------------------------------
    def start(self, scenario: "Scenario") -> "Scenario":
        """The scenario with the perturbed start (unchanged without ``x0``)."""
        if "x0" not in self.record:
            return scenario
        return replace(scenario, x0=tuple(float(v) for v in self.record["x0"]),
                       note=f"{scenario.note}; start offset {self.record['x0_offset']}")


# The physics backend's options that the world families draw (envs.terrain, envs.sensing,
# the steering servo of envs.vehicle_env / envs.physics), recorded under these names.
_WORLD_OPTIONS = ("steer_slew_rate", "steer_torque_limit", "sensing", "sensing_seed", "sensors",
                  "slope_pitch", "slope_roll", "rough_rms", "rough_correlation", "rough_seed",
                  "ice_x", "ice_y", "ice_length", "ice_width", "ice_friction", "push_force",
                  "push_direction", "push_time", "push_duration")


# -- sampling -----------------------------------------------------------------------------


def check(family: str, strength: str | float, backend: str) -> float:
    """Check a family, a strength (alias or magnitude) and a backend together; the
    magnitude. Raises :class:`PerturbationError` naming the valid choices."""
    if family not in FAMILIES:
        raise PerturbationError(f"unknown perturbation family {family!r}; valid: "
                                f"{', '.join(FAMILIES)}")
    m = magnitude_of(strength)
    if family not in families_for(backend):
        raise PerturbationError(
            f"family {family!r} changes the MuJoCo model, which the {backend!r} backend does "
            f"not have; valid there: {', '.join(families_for(backend))}")
    limit = magnitude_limit(family, backend)
    if m > limit:
        raise PerturbationError(
            f"magnitude {m:g} is beyond the physical limit of family {family!r}: valid "
            f"0 <= magnitude <= {limit:g} (docs/robustness/atlas.md)")
    return m


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _draw_friction(rng, r, facts, per_wheel, rec) -> None:
    lo, hi = r["scale"]
    if not per_wheel:
        rec["friction_scale"] = _uniform(rng, lo, hi)
        return
    scales = {w: _uniform(rng, lo, hi) for w in facts.wheels}
    rec["wheel_friction_scale"] = scales
    rec["wheel_friction"] = {w: facts.wheel_friction[w] * s for w, s in scales.items()}


def _draw_mass(rng, r, facts, rec) -> None:
    a = r["relative"]
    mass = {}
    inertia = {}
    for body in facts.bodies:
        mass[body] = _uniform(rng, 1.0 - a, 1.0 + a)
        inertia[body] = _uniform(rng, 1.0 - a, 1.0 + a)
    rec["body_mass_scale"] = mass
    rec["body_inertia_scale"] = inertia


def _draw_radius(rng, r, facts, rec) -> None:
    a = r["relative"]
    rec["wheel_radius_scale"] = {w: _uniform(rng, 1.0 - a, 1.0 + a) for w in facts.wheels}


def _draw_actuator(rng, r, system, facts, rec) -> None:
    g, lag = r["gain"], r["lag"]
    rec["input_gain"] = [_uniform(rng, 1.0 - g, 1.0 + g) for _ in range(system.m)]
    rec["input_lag"] = [_uniform(rng, 0.0, lag) for _ in range(system.m)]
    if facts is not None:
        rec["drive_gain_scale"] = _uniform(rng, 1.0 - g, 1.0 + g)
        if facts.has_steering:
            rec["steer_gain_scale"] = _uniform(rng, 1.0 - g, 1.0 + g)


def _draw_delay(rng, r, rec) -> None:
    rec["delay_periods"] = _uniform(rng, 0.0, r["periods"])


def _draw_noise(rng, r, rec) -> None:
    rec["noise_position_sigma"] = float(r["position"])
    rec["noise_angle_sigma"] = float(r["angle"])
    rec["noise_seed"] = int(rng.integers(0, 2**63 - 1))


def _draw_steering(rng, r, facts, rec) -> None:
    if not facts.has_steering:
        return  # nothing steers (the unicycle turns by its wheels)
    slew_time = _uniform(rng, 0.0, r["slew_time"])
    weakness = _uniform(rng, 0.0, r["weakness"])
    if slew_time > 0:
        rec["steer_slew_rate"] = 1.0 / slew_time
    if weakness > 0:
        rec["steer_torque_limit"] = 1.0 / weakness


def _draw_sensing(rng, r, rec) -> None:
    seed = int(rng.integers(0, 2**31 - 1))
    if r["fix_sigma"] <= 0:
        return  # nominal: the controller sees the true state
    tick = CONTROL_TIMESTEP
    rec["sensing"] = "fused"
    rec["sensing_seed"] = seed
    rec["sensors"] = {"fix_position_sigma": float(r["fix_sigma"]),
                      "fix_heading_sigma": float(r["heading_sigma"]),
                      "fix_period": max(float(r["fix_period"]), tick),
                      "fix_latency": tick * round(float(r["fix_latency"]) / tick),
                      "gyro_bias": float(r["gyro_bias"])}


def _draw_slope(rng, r, rec) -> None:
    a = r["angle"]
    pitch, roll = _uniform(rng, -a, a), _uniform(rng, -a, a)
    if a > 0:
        rec["slope_pitch"], rec["slope_roll"] = pitch, roll


def _draw_rough(rng, r, rec) -> None:
    seed = int(rng.integers(0, 2**31 - 1))
    if r["rms"] > 0:
        rec["rough_rms"] = float(r["rms"])
        rec["rough_correlation"] = 0.3
        rec["rough_seed"] = seed


def _draw_ice(rng, r, rec) -> None:
    # the centre of a 1.5 m square anywhere over the ground the parallel parking sweeps
    x, y = _uniform(rng, -0.5, 1.0), _uniform(rng, -0.25, 0.75)
    if r["friction"] < 1.0:
        rec.update(ice_x=x, ice_y=y, ice_length=1.5, ice_width=1.5,
                   ice_friction=float(r["friction"]))


def _draw_push(rng, r, facts, rec) -> None:
    t, direction = _uniform(rng, 1.0, 10.0), _uniform(rng, 0.0, 360.0)
    if r["dv"] > 0:
        duration = 0.2
        rec.update(push_force=float(r["dv"]) * facts.mass / duration, push_direction=direction,
                   push_time=t, push_duration=duration)


def _draw_initial(rng, r, system, x0, facts, rec) -> None:
    half = np.where(system.angle_mask, r["angle"], r["position"])
    x0 = np.asarray(x0, dtype=float)
    for _ in range(_MAX_INITIAL_DRAWS):
        offset = rng.uniform(-half, half)
        x = x0 + offset
        if not system.in_domain(x):
            continue
        if facts is not None and any(abs(x[i]) > facts.steering_limit for i in facts.steer_states):
            continue
        rec["x0_offset"] = [float(v) for v in offset]
        rec["x0"] = [float(v) for v in x]
        return
    raise PerturbationError(
        f"{system.name}: no start within ±{half.tolist()} of {x0.tolist()} lies inside the "
        f"domain after {_MAX_INITIAL_DRAWS} draws")


def sample(family: str, strength: str | float, scenario: "Scenario",
           seed: np.random.SeedSequence | int) -> Perturbation:
    """Draw the perturbation of one run of ``scenario`` from ``seed`` (a ``SeedSequence`` —
    see :func:`run_seed` — or an int).

    ``strength`` is an alias (``moderate``, ``max``; recorded as ``strength``) or a magnitude
    ``m >= 0`` (recorded as ``magnitude``); the ranges are :func:`ranges_at` of its magnitude,
    and the uniform variates do not depend on it, so run ``i`` at every magnitude is the same
    draw scaled (and magnitude 0.5 gives exactly the draws of ``moderate``). Each component of
    ``all`` draws from its own child stream, so adding a family to a sweep does not change the
    draws of the others. Raises :class:`PerturbationError` for an unknown family, a strength
    that is neither an alias nor a magnitude within the family's physical limit
    (:data:`MAGNITUDE_LIMITS`), or a model family on the kinematic backend.
    """
    from envs import systems

    magnitude = check(family, strength, scenario.backend)
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rec: dict[str, Any] = {"family": family}
    if isinstance(strength, str):
        rec["strength"] = strength
    else:
        rec["magnitude"] = magnitude
    if family == "none":
        return Perturbation(rec)
    system = systems.get(scenario.system)
    needs_facts = scenario.backend == "mujoco" and (family == "all" or family in (
        "wheel_friction", "mass", "wheel_radius", "actuator", "initial", "steering", "push"))
    facts = _vehicle_facts(scenario.system) if needs_facts else None
    components = [f for f in families_for(scenario.backend) if f not in ("none", "all")]
    chosen = components if family == "all" else [family]
    # Children built explicitly (not seq.spawn, which counts earlier spawns on the same
    # object): the draws depend on the seed's value only.
    streams = {name: np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, k))
               for k, name in enumerate(components)}
    for name in chosen:
        rng = np.random.default_rng(streams[name])
        r = ranges_at(name, magnitude)
        if name in ("friction", "wheel_friction"):
            _draw_friction(rng, r, facts, name == "wheel_friction", rec)
        elif name == "mass":
            _draw_mass(rng, r, facts, rec)
        elif name == "wheel_radius":
            _draw_radius(rng, r, facts, rec)
        elif name == "actuator":
            _draw_actuator(rng, r, system, facts, rec)
        elif name == "delay":
            _draw_delay(rng, r, rec)
        elif name == "noise":
            _draw_noise(rng, r, rec)
        elif name == "initial":
            _draw_initial(rng, r, system, scenario.x0, facts, rec)
        elif name == "steering":
            _draw_steering(rng, r, facts, rec)
        elif name == "sensing":
            _draw_sensing(rng, r, rec)
        elif name == "slope":
            _draw_slope(rng, r, rec)
        elif name == "rough":
            _draw_rough(rng, r, rec)
        elif name == "ice":
            _draw_ice(rng, r, rec)
        elif name == "push":
            _draw_push(rng, r, facts, rec)
    if family == "all" and "friction_scale" in rec and "wheel_friction" in rec:
        # Per-wheel friction is absolute in envs.physics (applied after the global factor):
        # fold the global factor in so that both draws act.
        rec["wheel_friction"] = {w: v * rec["friction_scale"]
                                 for w, v in rec["wheel_friction"].items()}
    return Perturbation(rec)
