<!--
  fwd_car: a front-wheel-drive car (thesis Example 1.1, eq. (1.2)-(1.12);
  docs/thesis/models.md#fwd_car).

  Front wheels driven and steered with Ackermann geometry, rigid (unsteered) rear axle with two
  free-rolling wheels. The thesis state is (phi, x, y, theta): (x, y) the rear-axle midpoint =
  origin of body "chassis", theta the chassis yaw, phi the steering angle of the virtual middle
  front wheel (bicycle model). Wheelbase l = 1 m as in the thesis.
  Inputs: v1 steering rate (integrated to phi), v2 forward speed of the rear-axle midpoint.
  Ackermann: front wheel i at lateral offset s_i steers to atan(tan(phi) / (1 - s_i tan(phi)/l))
  and rolls at v2 sqrt((1 - s_i tan(phi)/l)^2 + tan(phi)^2) / R.

  Sizes: wheel radius R = 0.15 m, track 0.50 m, wheelbase 1.00 m; virtual steering limit
  |phi| <= 1.0 rad (inner wheel 1.20 rad), steering joints limited to +-1.25 rad.
  Masses: chassis 40 kg, wheels 1.5 kg, steering knuckles 0.5 kg; total 47 kg.
  Static load per wheel N = 115 N, mu N R = 17 N m; drive torque limit 10 N m.
  Suspension: every wheel on a sprung vertical slide (class "suspension" of
  vehicle_defaults.xml: each corner carries 10 kg of the chassis, its default preload), so
  that on uneven ground all four wheels stay loaded; the knuckles and wheels are unsprung.
-->
<mujoco model="fwd_car">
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
        <joint name="rear_left_suspension" class="suspension"/>
        <joint name="rear_left_spin" class="free_wheel_joint"/>
        <!-- disc 1.5 kg, R 0.15, width 0.06 -->
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
        <geom name="rear_left_collision" class="wheel_collision" size="0.15"/>
        <geom name="rear_left_visual" class="wheel_visual" size="0.15 0.03"/>
        <site name="rear_left_touch" class="touch_site" size="0.16"/>
      </body>
      <body name="rear_right_wheel" pos="0 -0.25 0">
        <joint name="rear_right_suspension" class="suspension"/>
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
    <jointvel name="front_left_spin_rate" joint="front_left_drive"/>
    <jointvel name="front_right_spin_rate" joint="front_right_drive"/>
    <jointvel name="rear_left_spin_rate" joint="rear_left_spin"/>
    <jointvel name="rear_right_spin_rate" joint="rear_right_spin"/>
    <touch name="front_left_load" site="front_left_touch"/>
    <touch name="front_right_load" site="front_right_touch"/>
    <touch name="rear_left_load" site="rear_left_touch"/>
    <touch name="rear_right_load" site="rear_right_touch"/>
  </sensor>
</mujoco>
