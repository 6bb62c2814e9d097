<!--
  trailer_robot: the front-wheel-drive car of fwd_car.xml towing a one-axle trailer
  (thesis §3.6.3 eq. (3.120); docs/thesis/models.md#trailer_robot).

  The trailer is hitched at the car's rear-axle midpoint (a ball coupling at the origin of body
  "chassis": the yaw hinge "hitch" and a free pitch and roll, so that the trailer rests on the
  hitch and its own two wheels and the car keeps all four wheels' loads whatever the wheels'
  radii), its axle d = 1 m behind the hitch, two free-rolling wheels. Car wheelbase l = 1 m.
  Thesis state (x1, x2, x3, x4, x5): (x1, x2) the car's rear-axle midpoint, x3 the virtual
  (bicycle) steering angle, x4 the car yaw, x5 the trailer yaw (= x4 + hitch angle).
  Inputs: u1 driving speed of the steered front wheels (the car's rear-axle speed is
  cos(x3) u1), u2 steering rate. Per-wheel steering and speeds: Ackermann, as in fwd_car.xml.

  Sizes: wheel radius R = 0.15 m, track 0.50 m; virtual steering limit |x3| <= 1.0 rad.
  Masses: car 47 kg as fwd_car, trailer 15 kg + 2 wheels 1.5 kg (its centre of mass 0.25 m
  ahead of its axle: about a quarter of its weight rests on the hitch).
  Static loads: car front wheels 118 N, rear wheels 131 N, trailer wheels 70 N; mu N R =
  17 N m on the driven front wheels; drive torque limit 10 N m.
  Suspension: the car's four wheels on sprung vertical slides (class "suspension" of
  vehicle_defaults.xml). Each corner carries 10 kg of the car's chassis; the rear corners
  also half the trailer's weight on the hitch (15 kg x 0.25 m / 1 m / 2 = 1.875 kg), so their
  preload is springref = -11.875 kg x g / k = -0.011875 m. The trailer's two wheels and the
  ball coupling make three supports, which a rigid trailer keeps loaded.
-->
<mujoco model="trailer_robot">
  <include file="vehicle_defaults.xml"/>

  <worldbody>
    <body name="chassis" pos="0 0 0.15" childclass="vehicle">
      <freejoint name="root"/>
      <!-- box 1.3 x 0.4 x 0.2 m, 40 kg, centred between the axles -->
      <inertial pos="0.5 0 0.05" mass="40" diaginertia="0.6667 5.7667 6.1667"/>
      <geom name="chassis_shell" class="body_visual" size="0.65 0.2 0.1" pos="0.5 0 0.1"/>
      <geom name="heading_marker" type="box" size="0.1 0.03 0.005" pos="1.0 0 0.205"
            material="marker"/>
      <geom name="rear_axle" class="metal_visual" fromto="0 -0.22 0 0 0.22 0" size="0.02"/>
      <geom name="front_axle" class="metal_visual" fromto="1 -0.22 0 1 0.22 0" size="0.02"/>
      <site name="reference" pos="0 0 -0.15"/>

      <!-- slip sites of the rear wheels (chassis-fixed, at the contacts) -->
      <site name="rear_left_contact" class="contact_site" pos="0 0.25 -0.15"/>
      <site name="rear_right_contact" class="contact_site" pos="0 -0.25 -0.15"/>

      <!-- rear axle: free-rolling wheels -->
      <body name="rear_left_wheel" pos="0 0.25 0">
        <joint name="rear_left_suspension" class="suspension" springref="-0.011875"/>
        <joint name="rear_left_spin" class="free_wheel_joint"/>
        <!-- disc 1.5 kg, R 0.15, width 0.06 -->
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
        <geom name="rear_left_collision" class="wheel_collision" size="0.15"/>
        <geom name="rear_left_visual" class="wheel_visual" size="0.15 0.03"/>
        <site name="rear_left_touch" class="touch_site" size="0.16"/>
      </body>
      <body name="rear_right_wheel" pos="0 -0.25 0">
        <joint name="rear_right_suspension" class="suspension" springref="-0.011875"/>
        <joint name="rear_right_spin" class="free_wheel_joint"/>
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
        <geom name="rear_right_collision" class="wheel_collision" size="0.15"/>
        <geom name="rear_right_visual" class="wheel_visual" size="0.15 0.03"/>
        <site name="rear_right_touch" class="touch_site" size="0.16"/>
      </body>

      <!-- front axle: steered (knuckle) and driven (wheel) -->
      <body name="front_left_knuckle" pos="1 0.25 0">
        <joint name="front_left_suspension" class="suspension"/>
        <joint name="front_left_steer" class="steer_joint" range="-1.25 1.25"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <site name="front_left_contact" class="contact_site" pos="0 0 -0.15"/>
        <body name="front_left_wheel">
          <joint name="front_left_drive" class="drive_joint" actuatorfrcrange="-10 10"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="front_left_collision" class="wheel_collision" size="0.15"/>
          <geom name="front_left_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="front_left_touch" class="touch_site" size="0.16"/>
        </body>
      </body>
      <body name="front_right_knuckle" pos="1 -0.25 0">
        <joint name="front_right_suspension" class="suspension"/>
        <joint name="front_right_steer" class="steer_joint" range="-1.25 1.25"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <site name="front_right_contact" class="contact_site" pos="0 0 -0.15"/>
        <body name="front_right_wheel">
          <joint name="front_right_drive" class="drive_joint" actuatorfrcrange="-10 10"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="front_right_collision" class="wheel_collision" size="0.15"/>
          <geom name="front_right_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="front_right_touch" class="touch_site" size="0.16"/>
        </body>
      </body>

      <!-- trailer: ball coupling at the rear-axle midpoint of the car -->
      <body name="trailer" pos="0 0 0">
        <joint name="hitch" class="hitch_joint"/>
        <joint name="hitch_pitch" class="hitch_tilt_joint" axis="0 1 0"/>
        <joint name="hitch_roll" class="hitch_tilt_joint" axis="1 0 0"/>
        <!-- load bed 1.1 x 0.4 x 0.16 m (inertia of a box), 15 kg, centre of mass 0.75 m behind the hitch -->
        <inertial pos="-0.75 0 0.05" mass="15" diaginertia="0.2320 1.5445 1.7125"/>
        <geom name="trailer_shell" class="trailer_visual" size="0.45 0.2 0.08" pos="-0.75 0 0.12"/>
        <geom name="drawbar" class="metal_visual" fromto="0 0 0.04 -0.3 0 0.04" size="0.025"/>
        <geom name="trailer_axle" class="metal_visual" fromto="-1 -0.22 0 -1 0.22 0" size="0.02"/>
        <site name="trailer_left_contact" class="contact_site" pos="-1 0.25 -0.15"/>
        <site name="trailer_right_contact" class="contact_site" pos="-1 -0.25 -0.15"/>
        <body name="trailer_left_wheel" pos="-1 0.25 0">
          <joint name="trailer_left_spin" class="free_wheel_joint"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="trailer_left_collision" class="wheel_collision" size="0.15"/>
          <geom name="trailer_left_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="trailer_left_touch" class="touch_site" size="0.16"/>
        </body>
        <body name="trailer_right_wheel" pos="-1 -0.25 0">
          <joint name="trailer_right_spin" class="free_wheel_joint"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="trailer_right_collision" class="wheel_collision" size="0.15"/>
          <geom name="trailer_right_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="trailer_right_touch" class="touch_site" size="0.16"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- steering: target angle (activation limited to the joint range) + rate feedforward -->
    <intvelocity name="front_left_steer_servo" class="steer_servo" joint="front_left_steer"
                 actrange="-1.25 1.25"/>
    <intvelocity name="front_right_steer_servo" class="steer_servo" joint="front_right_steer"
                 actrange="-1.25 1.25"/>
    <velocity name="front_left_steer_rate" class="steer_rate" joint="front_left_steer"/>
    <velocity name="front_right_steer_rate" class="steer_rate" joint="front_right_steer"/>
    <!-- drive: wheel angle target + wheel rate feedforward -->
    <intvelocity name="front_left_drive_servo" class="drive_servo" joint="front_left_drive"/>
    <intvelocity name="front_right_drive_servo" class="drive_servo" joint="front_right_drive"/>
    <velocity name="front_left_drive_rate" class="drive_rate" joint="front_left_drive"/>
    <velocity name="front_right_drive_rate" class="drive_rate" joint="front_right_drive"/>
  </actuator>

  <sensor>
    <velocimeter name="front_left_contact_velocity" site="front_left_contact"/>
    <velocimeter name="front_right_contact_velocity" site="front_right_contact"/>
    <velocimeter name="rear_left_contact_velocity" site="rear_left_contact"/>
    <velocimeter name="rear_right_contact_velocity" site="rear_right_contact"/>
    <velocimeter name="trailer_left_contact_velocity" site="trailer_left_contact"/>
    <velocimeter name="trailer_right_contact_velocity" site="trailer_right_contact"/>
    <jointvel name="front_left_spin_rate" joint="front_left_drive"/>
    <jointvel name="front_right_spin_rate" joint="front_right_drive"/>
    <jointvel name="rear_left_spin_rate" joint="rear_left_spin"/>
    <jointvel name="rear_right_spin_rate" joint="rear_right_spin"/>
    <jointvel name="trailer_left_spin_rate" joint="trailer_left_spin"/>
    <jointvel name="trailer_right_spin_rate" joint="trailer_right_spin"/>
    <touch name="front_left_load" site="front_left_touch"/>
    <touch name="front_right_load" site="front_right_touch"/>
    <touch name="rear_left_load" site="rear_left_touch"/>
    <touch name="rear_right_load" site="rear_right_touch"/>
    <touch name="trailer_left_load" site="trailer_left_touch"/>
    <touch name="trailer_right_load" site="trailer_right_touch"/>
  </sensor>
</mujoco>
