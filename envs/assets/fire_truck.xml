<!--
  fire_truck: a tiller fire truck, cab + steerable trailer on three axles
  (thesis §3.6.2 eq. (3.110); docs/thesis/models.md#fire_truck, Chapter 3 ordering).

  Cab: steered front axle (Ackermann, free-rolling wheels) and a rigid rear axle whose two
  wheels are driven (rear-wheel drive, with per-wheel speeds as an electronic differential).
  Cab wheelbase l0 = 1 m. The trailer is hitched axle-to-axle: a ball coupling over the cab's
  rear-axle midpoint (the origin of body "cab"): the yaw hinge "hitch" and a free pitch and
  roll, so that the trailer rests on the hitch and its own axle and the cab's driven axle keeps
  its load whatever the wheels' radii (a yaw hinge alone makes the three axles one frame that
  rests on three of its six wheels, and a small difference of radii lifts the driven axle).
  The trailer's rear axle, l1 = 1 m behind the hitch, is steered by the tiller (Ackermann
  about the trailer's instantaneous centre, free-rolling wheels).
  Thesis state (phi1, phi0, x, y, theta0, theta1): phi1 the virtual trailer (tiller) steering
  angle relative to the trailer, phi0 the virtual front steering angle relative to the cab,
  (x, y) the cab's rear-axle midpoint, theta0 the cab yaw, theta1 the trailer yaw.
  Inputs: w3 tiller steering rate, w2 front steering rate, w1 driving velocity normalised so
  that x' = w1: the cab's rear-axle speed is w1 / cos(theta0).

  Sizes: wheel radius R = 0.15 m, track 0.50 m on all axles; virtual steering limits
  |phi0|, |phi1| <= 1.0 rad, steering joints limited to +-1.25 rad.
  Masses: cab 40 kg, trailer 20 kg (centre of mass 0.4 m ahead of its axle, so 40 % of it
  rests on the hitch), wheels 1.5 kg, knuckles 0.5 kg; total 71 kg.
  Static loads: cab front wheels 118 N, rear wheels 152 N (mu N R = 23 N m), trailer wheels
  79 N; drive torque limit 16 N m.
-->
<mujoco model="fire_truck">
  <include file="vehicle_defaults.xml"/>

  <worldbody>
    <body name="cab" pos="0 0 0.15" childclass="vehicle">
      <freejoint name="root"/>
      <!-- box 1.3 x 0.4 x 0.2 m, 40 kg, centred between the axles -->
      <inertial pos="0.5 0 0.05" mass="40" diaginertia="0.6667 5.7667 6.1667"/>
      <geom name="cab_shell" class="body_visual" size="0.65 0.2 0.1" pos="0.5 0 0.1"/>
      <geom name="heading_marker" type="box" size="0.1 0.03 0.005" pos="1.0 0 0.205"
            material="marker"/>
      <geom name="rear_axle" class="metal_visual" fromto="0 -0.22 0 0 0.22 0" size="0.02"/>
      <geom name="front_axle" class="metal_visual" fromto="1 -0.22 0 1 0.22 0" size="0.02"/>
      <site name="reference" pos="0 0 -0.15"/>
      <site name="rear_left_contact" class="contact_site" pos="0 0.25 -0.15"/>
      <site name="rear_right_contact" class="contact_site" pos="0 -0.25 -0.15"/>

      <!-- cab rear axle: driven wheels -->
      <body name="rear_left_wheel" pos="0 0.25 0">
        <joint name="rear_left_drive" class="drive_joint" actuatorfrcrange="-16 16"/>
        <!-- disc 1.5 kg, R 0.15, width 0.06 -->
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
        <geom name="rear_left_collision" class="wheel_collision" size="0.15"/>
        <geom name="rear_left_visual" class="wheel_visual" size="0.15 0.03"/>
        <site name="rear_left_touch" class="touch_site" size="0.16"/>
      </body>
      <body name="rear_right_wheel" pos="0 -0.25 0">
        <joint name="rear_right_drive" class="drive_joint" actuatorfrcrange="-16 16"/>
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
        <geom name="rear_right_collision" class="wheel_collision" size="0.15"/>
        <geom name="rear_right_visual" class="wheel_visual" size="0.15 0.03"/>
        <site name="rear_right_touch" class="touch_site" size="0.16"/>
      </body>

      <!-- cab front axle: steered, free-rolling -->
      <body name="front_left_knuckle" pos="1 0.25 0">
        <joint name="front_left_steer" class="steer_joint" range="-1.25 1.25"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <site name="front_left_contact" class="contact_site" pos="0 0 -0.15"/>
        <body name="front_left_wheel">
          <joint name="front_left_spin" class="free_wheel_joint"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="front_left_collision" class="wheel_collision" size="0.15"/>
          <geom name="front_left_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="front_left_touch" class="touch_site" size="0.16"/>
        </body>
      </body>
      <body name="front_right_knuckle" pos="1 -0.25 0">
        <joint name="front_right_steer" class="steer_joint" range="-1.25 1.25"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <site name="front_right_contact" class="contact_site" pos="0 0 -0.15"/>
        <body name="front_right_wheel">
          <joint name="front_right_spin" class="free_wheel_joint"/>
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
          <geom name="front_right_collision" class="wheel_collision" size="0.15"/>
          <geom name="front_right_visual" class="wheel_visual" size="0.15 0.03"/>
          <site name="front_right_touch" class="touch_site" size="0.16"/>
        </body>
      </body>

      <!-- trailer (ladder section): ball coupling over the cab's rear-axle midpoint -->
      <body name="trailer" pos="0 0 0">
        <joint name="hitch" class="hitch_joint"/>
        <joint name="hitch_pitch" class="hitch_tilt_joint" axis="0 1 0"/>
        <joint name="hitch_roll" class="hitch_tilt_joint" axis="1 0 0"/>
        <!-- box 1.2 x 0.4 x 0.16 m, 20 kg, centre of mass 0.6 m behind the hitch -->
        <inertial pos="-0.6 0 0.05" mass="20" diaginertia="0.3093 2.4427 2.6667"/>
        <geom name="trailer_shell" class="trailer_visual" size="0.5 0.2 0.08" pos="-0.65 0 0.12"/>
        <geom name="ladder" class="metal_visual" fromto="0.1 0 0.24 -1.1 0 0.24" size="0.03"/>
        <geom name="trailer_axle" class="metal_visual" fromto="-1 -0.22 0 -1 0.22 0" size="0.02"/>
        <!-- tiller-steered rear axle of the trailer -->
        <body name="trailer_left_knuckle" pos="-1 0.25 0">
          <joint name="trailer_left_steer" class="steer_joint" range="-1.25 1.25"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
          <site name="trailer_left_contact" class="contact_site" pos="0 0 -0.15"/>
          <body name="trailer_left_wheel">
            <joint name="trailer_left_spin" class="free_wheel_joint"/>
            <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
            <geom name="trailer_left_collision" class="wheel_collision" size="0.15"/>
            <geom name="trailer_left_visual" class="wheel_visual" size="0.15 0.03"/>
            <site name="trailer_left_touch" class="touch_site" size="0.16"/>
          </body>
        </body>
        <body name="trailer_right_knuckle" pos="-1 -0.25 0">
          <joint name="trailer_right_steer" class="steer_joint" range="-1.25 1.25"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
          <site name="trailer_right_contact" class="contact_site" pos="0 0 -0.15"/>
          <body name="trailer_right_wheel">
            <joint name="trailer_right_spin" class="free_wheel_joint"/>
            <inertial pos="0 0 0" mass="1.5" diaginertia="0.0088875 0.016875 0.0088875"/>
            <geom name="trailer_right_collision" class="wheel_collision" size="0.15"/>
            <geom name="trailer_right_visual" class="wheel_visual" size="0.15 0.03"/>
            <site name="trailer_right_touch" class="touch_site" size="0.16"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <intvelocity name="front_left_steer_servo" class="steer_servo" joint="front_left_steer"
                 actrange="-1.25 1.25"/>
    <intvelocity name="front_right_steer_servo" class="steer_servo" joint="front_right_steer"
                 actrange="-1.25 1.25"/>
    <intvelocity name="trailer_left_steer_servo" class="steer_servo" joint="trailer_left_steer"
                 actrange="-1.25 1.25"/>
    <intvelocity name="trailer_right_steer_servo" class="steer_servo" joint="trailer_right_steer"
                 actrange="-1.25 1.25"/>
    <velocity name="front_left_steer_rate" class="steer_rate" joint="front_left_steer"/>
    <velocity name="front_right_steer_rate" class="steer_rate" joint="front_right_steer"/>
    <velocity name="trailer_left_steer_rate" class="steer_rate" joint="trailer_left_steer"/>
    <velocity name="trailer_right_steer_rate" class="steer_rate" joint="trailer_right_steer"/>
    <intvelocity name="rear_left_drive_servo" class="drive_servo" joint="rear_left_drive"/>
    <intvelocity name="rear_right_drive_servo" class="drive_servo" joint="rear_right_drive"/>
    <velocity name="rear_left_drive_rate" class="drive_rate" joint="rear_left_drive"/>
    <velocity name="rear_right_drive_rate" class="drive_rate" joint="rear_right_drive"/>
  </actuator>

  <sensor>
    <velocimeter name="front_left_contact_velocity" site="front_left_contact"/>
    <velocimeter name="front_right_contact_velocity" site="front_right_contact"/>
    <velocimeter name="rear_left_contact_velocity" site="rear_left_contact"/>
    <velocimeter name="rear_right_contact_velocity" site="rear_right_contact"/>
    <velocimeter name="trailer_left_contact_velocity" site="trailer_left_contact"/>
    <velocimeter name="trailer_right_contact_velocity" site="trailer_right_contact"/>
    <jointvel name="front_left_spin_rate" joint="front_left_spin"/>
    <jointvel name="front_right_spin_rate" joint="front_right_spin"/>
    <jointvel name="rear_left_spin_rate" joint="rear_left_drive"/>
    <jointvel name="rear_right_spin_rate" joint="rear_right_drive"/>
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
