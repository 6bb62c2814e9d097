"""The wheel suspension of the car-based MuJoCo vehicles (class ``suspension`` of
``envs/assets/vehicle_defaults.xml``; docs/vehicles.md, Suspension): preloaded springs
that hold the static loads at the rigid model's geometry, near-critical damping, and every wheel
loaded on rough ground, where a rigid four-wheeled chassis rests on three."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import envs
from envs.sensing import make_estimator

G = 9.81
SPRUNG = ("fwd_car", "trailer_robot")
CORNERS = ("front_left", "front_right", "rear_left", "rear_right")


def _slides(model: mujoco.MjModel) -> dict[str, int]:
    """The suspension joint of each corner, by name."""
    return {c: model.joint(f"{c}_suspension").id for c in CORNERS}


@pytest.mark.parametrize("system", SPRUNG)
def test_preloaded_springs_hold_the_static_loads_at_the_rigid_height(system):
    """At rest on flat ground every slide stays at q = 0 (the rigid model's geometry), and each
    spring's preload k |springref| is its corner's load less the unsprung weight below it."""
    env = envs.make(system, "mujoco")
    tr = env.drive(lambda t: [0.0] * env.system.m, [0.0] * env.system.n, 1.0)
    m, d = env.physics.model.ptr, env.physics.data.ptr
    loads = dict(zip(env.vehicle.wheels, tr.channels["contact_force"][-1]))
    for corner, j in _slides(m).items():
        assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
        assert abs(d.qpos[m.jnt_qposadr[j]]) < 1e-5
        unsprung = m.body_subtreemass[m.jnt_bodyid[j]] * G
        preload = m.jnt_stiffness[j] * -m.qpos_spring[m.jnt_qposadr[j]]
        assert preload == pytest.approx(loads[corner] - unsprung, rel=0.01)


def test_static_sag_and_damping_from_the_car_s_masses():
    """Each corner carries a quarter of the chassis (its centre of mass midway between the
    axles): sag m_s g / k of 10 mm, and damping c / (2 sqrt(k m_s)) about critical."""
    m = envs.make("fwd_car", "mujoco").physics.model.ptr
    chassis = m.body("chassis").id
    assert m.body_ipos[chassis][0] == pytest.approx(0.5)  # midway between the axles
    m_s = m.body_mass[chassis] / 4.0
    for j in _slides(m).values():
        k, c = m.jnt_stiffness[j], m.dof_damping[m.jnt_dofadr[j]]
        assert m_s * G / k == pytest.approx(0.010, rel=0.01)
        assert c / (2.0 * math.sqrt(k * m_s)) == pytest.approx(1.0, abs=0.05)
        assert m.jnt_limited[j] and m.jnt_range[j][0] <= -0.02 and m.jnt_range[j][1] >= 0.02


@pytest.mark.slow
@pytest.mark.parametrize("system", SPRUNG)
def test_on_rough_ground_every_wheel_stays_loaded(system):
    """Driven straight at 0.3 m/s for 10 s over rough ground of RMS 5 mm (the `rough` family at
    moderate strength), every wheel carries load at 99 % of the ticks or more and both driven
    wheels their share on average (a rigid chassis leaves one of them unloaded at about half
    of them)."""
    env = envs.make(system, "mujoco", rough_rms=0.005, rough_correlation=0.3, rough_seed=0)
    speed = [0.0] * env.system.m
    speed[env.vehicle.speed_input] = 0.3
    tr = env.drive(lambda t: speed, [0.0] * env.system.n, 10.0)
    force = tr.channels["contact_force"][1:]
    assert (force > 0).mean(axis=0).min() >= 0.99
    driven = [env.vehicle.wheels.index(w) for w in ("front_left", "front_right")]
    mean = force[:, driven].mean(axis=0)
    assert mean.min() > 0.75 * mean.max()


def test_odometry_reads_the_spin_joint_of_a_sprung_wheel():
    """The rear wheel bodies hold the slide and the spin hinge; the encoders read the spin."""
    env = envs.make("fwd_car", "mujoco")
    m = env.physics.model.ptr
    est = make_estimator("odometry", env.vehicle, m, 0.01)
    spins = tuple(int(m.jnt_qposadr[m.joint(f"{w}_spin").id]) for w in ("rear_left", "rear_right"))
    assert est.wheel_qadr == spins
    assert est.track == pytest.approx(0.5)
