"""The MuJoCo tiller fire truck of ``envs/assets/fire_truck.xml`` (thesis eq. (3.110), Chapter 3
ordering ``x = (phi1, phi0, x, y, theta0, theta1)``, inputs ``(w3, w2, w1)``).

The cab's front axle steers by Ackermann about the cab's instantaneous centre (on its rear-axle
line); the cab's rear wheels are driven at ``v0 (1 - s_i tan(phi0) / l0)`` with the rear-axle
speed ``v0 = w1 / cos(theta0)`` (the model is normalised so that ``x' = w1``). The trailer is
hitched over the cab's rear-axle midpoint, so its instantaneous centre also lies on the cab's
rear-axle line; each tiller-steered trailer wheel points along the velocity of its contact
point: in the trailer frame, per unit hitch speed, the hitch moves along
``(cos D, sin D)`` with ``D = theta0 - theta1`` and the trailer turns at
``w = -sin(phi1 - D) / (l1 cos(phi1))`` (eq. (3.110)), so a wheel at ``(-l1, s)`` moves along
``(cos D - w s, sin D - w l1)``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from envs.vehicles.base import Vehicle, ackermann_angle

CAB_WHEELBASE = 1.0   # l0
TRAILER_LENGTH = 1.0  # l1, hitch to trailer axle
HALF_TRACK = 0.25


def trailer_wheel_angle(phi1: float, delta: float, lateral: float,
                        length: float = TRAILER_LENGTH) -> float:
    """Steering angle (relative to the trailer) of the tiller wheel at ``lateral`` for the
    virtual tiller angle ``phi1`` and cab-trailer angle ``delta = theta0 - theta1``."""
    w = -math.sin(phi1 - delta) / (length * math.cos(phi1))
    vx = math.cos(delta) - w * lateral
    vy = math.sin(delta) - w * length
    if vx < 0.0:
        vx, vy = -vx, -vy
    return math.atan2(vy, vx)


def trailer_virtual_angle(wheel_angle: float, delta: float, lateral: float,
                          length: float = TRAILER_LENGTH) -> float:
    """Inverse of :func:`trailer_wheel_angle`: the virtual tiller angle of one wheel angle."""
    t = math.tan(wheel_angle)
    w = (math.sin(delta) - t * math.cos(delta)) / (length - lateral * t)
    return math.atan2(math.sin(delta) - w * length, math.cos(delta))


def _trailer_wheel_angles(phi1: float, delta: float, laterals: Sequence[float],
                          length: float = TRAILER_LENGTH) -> list[float]:
    """:func:`trailer_wheel_angle` of several wheels at the same ``(phi1, delta)``, with the
    terms they share computed once (the same arithmetic per wheel)."""
    w = -math.sin(phi1 - delta) / (length * math.cos(phi1))
    cd, sd = math.cos(delta), math.sin(delta)
    out = []
    for lateral in laterals:
        vx = cd - w * lateral
        vy = sd - w * length
        if vx < 0.0:
            vx, vy = -vx, -vy
        out.append(math.atan2(vy, vx))
    return out


class FireTruck(Vehicle):
    system_name = "fire_truck"
    scene = "scene_fire_truck.xml"
    root_body = "cab"
    pose_bodies = ("cab", "trailer", "front_left_wheel", "front_right_wheel", "rear_left_wheel",
                   "rear_right_wheel", "trailer_left_wheel", "trailer_right_wheel")
    wheels = ("front_left", "front_right", "rear_left", "rear_right", "trailer_left",
              "trailer_right")
    steer_joints = ("front_left_steer", "front_right_steer", "trailer_left_steer",
                    "trailer_right_steer")
    drive_joints = ("rear_left_drive", "rear_right_drive")
    steer_states = (0, 1)   # phi1, phi0
    steer_inputs = (0, 1)   # w3, w2
    input_low = (-4.0, -4.0, -2.0)  # rear and front steering rates [rad/s], w1 [m/s]
    input_high = (4.0, 4.0, 2.0)
    steering_limit = 1.0
    speed_input = 2
    default_horizon = 200.0  # 3 x the slowest thesis controller (docs/physics_parking.md)
    wheelbase = CAB_WHEELBASE
    lateral = {"front_left": HALF_TRACK, "front_right": -HALF_TRACK,
               "rear_left": HALF_TRACK, "rear_right": -HALF_TRACK,
               "trailer_left": HALF_TRACK, "trailer_right": -HALF_TRACK}

    def __init__(self, model) -> None:
        super().__init__(model)
        a = self.qadr
        # qpos addresses and wheel constants for the per-tick code (no dictionary lookups).
        self._read_qadr = (a["front_left_steer"], a["front_right_steer"], a["hitch"],
                           a["trailer_left_steer"], a["trailer_right_steer"])
        self._trailer_lateral = (self.lateral["trailer_left"], self.lateral["trailer_right"])
        self._front_lateral = (self.lateral["front_left"], self.lateral["front_right"])
        self._rear = tuple((self.lateral[w], self.radius[w]) for w in ("rear_left",
                                                                        "rear_right"))

    def _extra_joints(self) -> tuple[str, ...]:
        return ("hitch",)

    def read_state(self, qpos: Sequence[float], x: float, y: float, yaw: float) -> list[float]:
        fl, fr, hitch, tl, tr = self._read_qadr
        # the mean of ackermann_virtual of the two front wheels, written out
        t_left, t_right = math.tan(qpos[fl]), math.tan(qpos[fr])
        phi0 = 0.5 * (math.atan2(t_left, 1.0 + HALF_TRACK * t_left / CAB_WHEELBASE)
                      + math.atan2(t_right, 1.0 + -HALF_TRACK * t_right / CAB_WHEELBASE))
        delta = -qpos[hitch]
        # trailer_virtual_angle of both tiller wheels, sharing sin and cos of delta.
        sd, cd = math.sin(delta), math.cos(delta)
        t_left, t_right = math.tan(qpos[tl]), math.tan(qpos[tr])
        w_left = (sd - t_left * cd) / (TRAILER_LENGTH - HALF_TRACK * t_left)
        w_right = (sd - t_right * cd) / (TRAILER_LENGTH - -HALF_TRACK * t_right)
        phi1 = 0.5 * (math.atan2(sd - w_left * TRAILER_LENGTH, cd)
                      + math.atan2(sd - w_right * TRAILER_LENGTH, cd))
        return [phi1, phi0, x, y, yaw, yaw - delta]

    def place(self, qpos: np.ndarray, state: np.ndarray) -> tuple[float, float, float]:
        phi1, phi0, x, y, theta0, theta1 = (float(v) for v in state)
        a = self.qadr
        t = math.tan(phi0)
        qpos[a["front_left_steer"]] = ackermann_angle(t, HALF_TRACK, CAB_WHEELBASE)
        qpos[a["front_right_steer"]] = ackermann_angle(t, -HALF_TRACK, CAB_WHEELBASE)
        delta = theta0 - theta1
        qpos[a["hitch"]] = -delta
        qpos[a["trailer_left_steer"]] = trailer_wheel_angle(phi1, delta, HALF_TRACK)
        qpos[a["trailer_right_steer"]] = trailer_wheel_angle(phi1, delta, -HALF_TRACK)
        return x, y, theta0

    def joint_commands(self, x: Sequence[float], steer_begin: Sequence[float],
                       steer_end: Sequence[float], u: Sequence[float], dt: float
                       ) -> tuple[list[float], list[float], list[float]]:
        w1 = u[2]
        theta0, theta1 = x[4], x[5]
        p1b, p0b = steer_begin
        p1e, p0e = steer_end
        # Cab and trailer yaw at the end of the tick, predicted by eq. (3.110).
        cos0 = math.cos(theta0)
        tb, te = math.tan(p0b), math.tan(p0e)
        theta0_end = theta0 + dt * tb / cos0 * w1 / CAB_WHEELBASE
        theta1_end = theta1 - dt * math.sin(p1b - theta0 + theta1) / (
            math.cos(p1b) * cos0) * w1 / TRAILER_LENGTH
        db, de = theta0 - theta1, theta0_end - theta1_end
        angles, steer_rates = [], []
        for s in self._front_lateral:
            a0 = math.atan2(tb, 1.0 - s * tb / CAB_WHEELBASE)  # ackermann_angle, written out
            angles.append(a0)
            steer_rates.append((math.atan2(te, 1.0 - s * te / CAB_WHEELBASE) - a0) / dt)
        begin = _trailer_wheel_angles(p1b, db, self._trailer_lateral)
        end = _trailer_wheel_angles(p1e, de, self._trailer_lateral)
        for a0, a1 in zip(begin, end):
            angles.append(a0)
            steer_rates.append((a1 - a0) / dt)
        v0b = w1 / cos0
        v0e = w1 / math.cos(theta0_end)
        drive = []
        for s, radius in self._rear:
            speed = 0.5 * (v0b * (1.0 - s * tb / CAB_WHEELBASE)
                           + v0e * (1.0 - s * te / CAB_WHEELBASE))
            drive.append(speed / radius)
        return angles, steer_rates, drive
