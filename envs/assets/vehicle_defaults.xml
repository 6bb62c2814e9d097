<!--
  nhpark vehicles: what every vehicle model shares (included by unicycle.xml, fwd_car.xml,
  trailer_robot.xml and fire_truck.xml; each scene_*.xml adds the floor and light).

  Conventions: SI units; body frames have x forward, y to the left, z up. A wheel body spins about
  its local y axis (positive spin rolls the wheel forward along +x). A vehicle's reference point
  (the thesis' (x, y)) is the origin of its root body, placed at wheel-centre height above the
  midpoint of the reference axle.

  Contact settings (the measurements behind them are in docs/vehicles.md):
  * Wheels collide as spheres (radius = wheel radius), cylinders are for looks only. A sphere
    on a plane gives one steady contact right under the wheel centre; cylinder collision wheels
    flicker between contact points every step and cause most of the drift from the kinematic
    model.
    A sphere also puts the steering axis through the contact point (zero scrub radius), so
    steering at standstill needs no torque against the tyre.
  * Only wheels and casters collide, and only with the floor: contype 0 / conaffinity 1 on
    wheels, contype 1 / conaffinity 0 on the floor, 0 / 0 on everything else.
  * condim 3 (sliding friction only), elliptic friction cone.
  * solref time constant 0.003 s = 1.5 x timestep, damping ratio 1: stiff enough that the
    rolling radius stays the geometric one, soft enough to be stable at a 2 ms step.
  * Timestep 2 ms with the "discrete" integrator, which treats servo stiffness and damping
    implicitly (with implicitfast, stiff velocity servos over-rotate a differential drive
    against its odometry; there solref >= 2 x timestep, modest gains and armature help).
  * Drive torque limits (joint actuatorfrcrange) are set per vehicle below mu N R, the largest
    torque the tyre can pass on to the floor (mu = 1, N the static wheel load, R the radius),
    so a servo saturates before the wheel spins. Steering joints have no torque limit: with the
    discrete integrator a clamped servo torque is no longer the linear spring/damper the
    implicit update assumes, and a clamped steering servo gets stuck off its target.
  * Drive servo gains (kp 450 N m/rad, kv 18 N m s/rad; the unicycle a third of that) were
    chosen by measurement: stiffer gains made the drive loop ring against the tyre contact;
    the gains below keep every validation pattern close to the kinematic model
    (docs/vehicles.md, Validation).
-->
<mujoco model="nhpark vehicle defaults">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="discrete" cone="elliptic" gravity="0 0 -9.81"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.77"/>
    <material name="floor" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.05"/>
    <material name="body_paint" rgba="0.80 0.20 0.15 1"/>
    <material name="trailer_paint" rgba="0.90 0.70 0.15 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="metal" rgba="0.60 0.62 0.65 1"/>
    <material name="marker" rgba="0.15 0.45 0.85 1"/>
  </asset>

  <default>
    <default class="vehicle">
      <!-- Everything that is not a wheel is visual only. -->
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <site group="4" size="0.01"/>

      <default class="body_visual">
        <geom type="box" material="body_paint"/>
      </default>
      <default class="trailer_visual">
        <geom type="box" material="trailer_paint"/>
      </default>
      <default class="metal_visual">
        <geom type="capsule" material="metal"/>
      </default>

      <!-- Wheels: sphere for contact, cylinder (axis along the wheel's y) for looks. -->
      <default class="wheel_collision">
        <geom type="sphere" contype="0" conaffinity="1" condim="3" priority="1"
              friction="1.0 0.005 0.0001" solref="0.003 1" solimp="0.9 0.95 0.001"
              group="3" rgba="0.5 0.5 0.5 0.3"/>
      </default>
      <default class="wheel_visual">
        <geom type="cylinder" zaxis="0 1 0" material="tyre"/>
      </default>

      <!-- Driven wheel: spin joint, armature for the motor's rotor, drive torque limits set
           per vehicle with actuatorfrcrange. -->
      <default class="drive_joint">
        <joint type="hinge" axis="0 1 0" damping="0.01" armature="0.01"/>
      </default>
      <!-- Passive (rolling) wheel: a bearing with a little friction. -->
      <default class="free_wheel_joint">
        <joint type="hinge" axis="0 1 0" damping="0.002" armature="0.001"/>
      </default>
      <!-- Steering knuckle: vertical axis through the wheel centre. -->
      <default class="steer_joint">
        <joint type="hinge" axis="0 0 1" damping="0.05" armature="0.01"/>
      </default>
      <!-- Trailer hitch: free yaw about the hitch point. -->
      <default class="hitch_joint">
        <joint type="hinge" axis="0 0 1" damping="0.01"/>
      </default>
      <!-- Trailer coupling's pitch and roll (after the yaw hinge, about the trailer's own
           lateral and longitudinal axes): a ball coupling, so that the trailer rests on the
           hitch and its own wheels and every axle keeps its load when the wheels' radii or
           the ground's height differ. -->
      <default class="hitch_tilt_joint">
        <joint type="hinge" damping="0.01" range="-0.3 0.3"/>
      </default>

      <!-- Suspension: a vertical slide between the chassis and a wheel's knuckle or axle body
           (the joint comes before the body's steer or spin hinge, so it slides along the
           chassis' z, and q > 0 raises the wheel towards the chassis). A spring and damper of
           a stiff, short-travel small vehicle: each corner of the car carries m_s = 10 kg of
           sprung mass (its chassis, 40 kg, centred between the axles) and sags s = 10 mm
           under it, k = m_s g / s = 9810 N/m (ride frequency sqrt(k / m_s) / 2 pi = 5.0 Hz);
           critical damping c = 2 sqrt(k m_s) = 626 N s/m. springref = -m_s g / k is the
           preload: at q = 0 the spring holds its static load, so a vehicle at rest on flat
           ground stands at the rigid model's height and geometry. A corner with another
           static load sets its own springref. Travel +-30 mm, six times the RMS of the
           `rough` family's ground. -->
      <default class="suspension">
        <joint type="slide" axis="0 0 1" stiffness="9810" damping="626" springref="-0.01"
               range="-0.03 0.03"/>
      </default>

      <!-- Slip is read at a site on the non-spinning parent of each wheel, at the wheel's
           contact point (the wheel centre minus R along z); touch sites sit on the wheel. -->
      <default class="contact_site">
        <site type="sphere" size="0.012" rgba="0.9 0.9 0.1 1"/>
      </default>
      <default class="touch_site">
        <site type="sphere" rgba="0 0 0 0"/>
      </default>

      <!-- Actuators come in pairs on the same joint, both fed the same rate command (rad/s):
           an integrated-velocity servo (its activation integrates the rate into a target angle
           and a spring pulls the joint to it) plus a velocity servo (the same rate as a
           damping feedforward). Together: force = kp (target - q) + kv (rate - qdot), which
           follows a ramp of the target without lag. -->
      <default class="drive_servo">
        <intvelocity kp="450"/>
      </default>
      <default class="drive_rate">
        <velocity kv="18"/>
      </default>
      <default class="steer_servo">
        <intvelocity kp="800"/>
      </default>
      <default class="steer_rate">
        <velocity kv="30"/>
      </default>
    </default>
  </default>
</mujoco>
