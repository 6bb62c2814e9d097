"""Terrain and disturbances of the MuJoCo scenes: slope, ice, rough ground, pushes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import envs
from envs.model import load_model
from envs.terrain import Push, Terrain

G = 9.81


def _rest(system: str, seconds: float, x0=None, **options):
    env = envs.make(system, "mujoco", **options)
    x0 = [0.0] * env.system.n if x0 is None else x0
    return env, env.drive(lambda t: [0.0] * env.system.m, x0, seconds)


def test_slope_turns_gravity_and_keeps_its_magnitude():
    m = load_model("fwd_car", slope_pitch=10.0, slope_roll=-5.0)
    g = m.opt.gravity
    p, r = math.radians(10.0), math.radians(-5.0)
    np.testing.assert_allclose(g, G * np.array([-math.sin(p), -math.cos(p) * math.sin(r),
                                                -math.cos(p) * math.cos(r)]), rtol=1e-12)
    assert np.linalg.norm(g) == pytest.approx(G)


def test_on_a_slope_the_wheels_carry_the_normal_component_of_the_weight():
    """At rest on a 10 deg slope the wheel loads sum to m g cos(10 deg)."""
    env, tr = _rest("fwd_car", 1.0, slope_pitch=10.0)
    mass = float(np.sum(env.physics.model.ptr.body_mass))
    load = tr.channels["contact_force"][-1].sum()
    assert load == pytest.approx(mass * G * math.cos(math.radians(10.0)), rel=0.02)


def test_ice_under_a_parked_car_on_a_slope_lets_it_slide():
    """friction 0.1 < tan 10 deg: on ice the car slides downhill (-x); on the plain floor the
    held wheels keep it where it is."""
    ice = dict(ice_x=0.5, ice_y=0.0, ice_length=3.0, ice_width=2.0, ice_friction=0.1)
    _, dry = _rest("fwd_car", 1.0, slope_pitch=10.0)
    _, wet = _rest("fwd_car", 1.0, slope_pitch=10.0, **ice)
    assert abs(dry.x[-1, 1] - dry.x[0, 1]) < 2e-3
    assert wet.x[-1, 1] - wet.x[0, 1] < -0.05


def test_ice_is_a_thin_sheet_of_its_own_friction():
    m = load_model("unicycle", ice_x=1.0, ice_y=2.0, ice_length=0.5, ice_width=0.4,
                   ice_friction=0.2)
    g = m.geom("ice")
    assert m.geom_friction[g.id, 0] == pytest.approx(0.2)
    assert m.geom_priority[g.id] > max(m.geom_priority[m.geom("left_collision").id], 0)
    np.testing.assert_allclose(m.geom_size[g.id], [0.25, 0.2, 0.0005])
    np.testing.assert_allclose(m.geom_pos[g.id], [1.0, 2.0, 0.0005])


def test_rough_ground_has_the_stated_rms_and_correlation_length():
    """Gaussian correlation exp(-d^2 / l^2): at lag l the normalised autocorrelation is 1/e."""
    terrain = Terrain(rough_rms=0.005, rough_correlation=0.4, rough_seed=3)
    h = terrain.heights()
    assert h.mean() == pytest.approx(0.0, abs=1e-12)
    assert h.std() == pytest.approx(0.005, rel=1e-9)
    lag = round(0.4 / 0.04)
    rho = np.mean(h[:, lag:] * h[:, :-lag]) / h.var()
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)
    assert np.array_equal(h, Terrain(rough_rms=0.005, rough_correlation=0.4,
                                     rough_seed=3).heights())  # the seed decides it


def test_a_vehicle_settles_onto_rough_ground():
    env, tr = _rest("unicycle", 0.5, rough_rms=0.01, rough_correlation=0.3, rough_seed=1)
    loads = tr.channels["contact_force"][-1]
    assert np.all(loads > 0)  # every wheel touches the ground
    assert tr.status == "timeout"


def test_a_run_ends_before_the_vehicle_drives_off_the_rough_ground():
    """The height field is ROUGH_EXTENT m wide; a vehicle driven towards its end stops as
    left_domain while every wheel is still on it, not after falling off."""
    from envs.terrain import ROUGH_EXTENT
    from envs.vehicle_env import GROUND_MARGIN

    env = envs.make("unicycle", "mujoco", rough_rms=0.005, rough_seed=3)
    # the unicycle's inputs: (turn rate, speed)
    tr = env.drive(lambda t: [0.0, 1.0], [0.0, ROUGH_EXTENT / 2 - GROUND_MARGIN - 1.0, 0.0],
                   4.0)
    assert tr.status == "left_domain" and "end of the ground" in tr.reason
    x = tr.x[-1, 1]
    assert ROUGH_EXTENT / 2 - GROUND_MARGIN < x < ROUGH_EXTENT / 2 - GROUND_MARGIN + 0.05
    assert tr.t_final < 3.0
    flat = envs.make("unicycle", "mujoco").drive(lambda t: [0.0, 1.0], [0.0, 5.0, 0.0], 4.0)
    assert flat.status == "timeout"  # the plane has no end


def test_a_push_is_a_recorded_force_that_slides_the_car_beyond_friction():
    """800 N sideways for 0.2 s exceeds the tyres' grip (mu m g, about 460 N for 47 kg) and the
    car slides; 100 N does not move it. The push is the run's push_force channel."""
    def push(force):
        return _rest("fwd_car", 1.0, push_force=force, push_direction=90.0, push_time=0.3,
                     push_duration=0.2)[1]

    strong, weak = push(800.0), push(100.0)
    f = strong.channels["push_force"]
    on = (strong.t >= 0.3 - 1e-9) & (strong.t < 0.5 - 1e-9)
    np.testing.assert_allclose(f[on], [[0.0, 800.0]] * int(on.sum()), atol=1e-9)
    assert np.all(f[~on] == 0.0)
    assert strong.meta["push"]["push_force"] == 800.0
    assert strong.x[-1, 2] - strong.x[0, 2] > 0.01
    assert abs(weak.x[-1, 2] - weak.x[0, 2]) < 1e-3


@pytest.mark.parametrize("options,message", [
    ({"slope_pitch": 30.0}, r"slope_pitch must be within \+-20 deg"),
    ({"slope_roll": float("nan")}, "slope_roll must be a finite number"),
    ({"ice_length": 1.0, "ice_width": 1.0, "ice_friction": 0.0}, r"ice_friction must be in \(0, 1\]"),
    ({"rough_rms": 0.1}, r"rough_rms must be in \[0, 0.03\] m"),
    ({"push_force": -5.0}, "push_force must be >= 0 N"),
    ({"push_force": 10.0, "push_duration": 0.0}, "push_duration > 0"),
])
def test_bad_terrain_options_name_the_valid_range(options, message):
    with pytest.raises(ValueError, match=message):
        envs.make("fwd_car", "mujoco", **options)


def test_no_push_below_zero_force():
    assert Push.of({}) is None
    assert Push.of({"push_force": 0.0}) is None
