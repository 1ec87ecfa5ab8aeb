<!--
  CAT 793D-class haul truck for high-impact shovel loading (HISLO), 3-D.

  x forward, y left, z up; the frame origin is the sprung mass's centre of gravity. Every number
  here is a placeholder that hislo.sims.truck overwrites from TruckConfig (configs/truck.yaml
  states each value and where it comes from); this file fixes the structure and the names.

  Structure (every body, joint, site, sensor, tendon and actuator is named):
    frame (frame + dump bed: sprung mass), heave / pitch / roll against the world
      wheel_<corner>: unsprung mass per corner, on strut_<corner> (slide: strut compression > 0)
      payload: the material in the bed, welded to the frame at the landing point
      cab: on its mounts (heave / pitch / roll)
        seat: on its suspension (heave), carrying the operator; site seat at its centre of mass
    tyre_<corner>: spatial tendon from the ground contact to the wheel centre (tyre spring)
    hislo: force actuator at the landing point (the falling material, and the shovel holding
           what has not landed yet)
-->
<mujoco model="cat793d_hislo">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- 2 ms: 500 Hz seat samples (ISO 2631-1 weightings need >= 400 Hz); implicitfast keeps the
       stiff strut dampers (c/m of about 250 1/s at the wheels) stable at that step. -->
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <size memory="256K"/>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.8 0.6 0.1 1"/>
    <site size="0.1" rgba="1 0 0 1"/>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="30 30 0.1" rgba="0.5 0.45 0.4 1"/>
    <camera name="side" pos="4 -22 5" xyaxes="1 0 0 0 0.25 1"/>
    <site name="ground_front_left" pos="3.2 2.6 0"/>
    <site name="ground_front_right" pos="3.2 -2.6 0"/>
    <site name="ground_rear_left" pos="-2.7 2.3 0"/>
    <site name="ground_rear_right" pos="-2.7 -2.3 0"/>

    <body name="frame" pos="0 0 2.5">
      <joint name="frame_heave" type="slide" axis="0 0 1"/>
      <joint name="frame_pitch" type="hinge" axis="0 1 0"/>
      <joint name="frame_roll" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="120000" diaginertia="3e5 1.5e6 1.6e6"/>
      <geom name="frame_rails" type="box" size="5 1.2 0.4" pos="0.5 0 -0.2"/>
      <geom name="bed" type="box" size="4.5 3.4 1.1" pos="-1.2 0 1.4" rgba="0.85 0.7 0.1 0.6"/>
      <site name="bed_landing" pos="-1.5 0 1.2"/>

      <body name="payload" pos="-1.5 0 1.2">
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <geom name="payload_pile" type="ellipsoid" size="2.5 2.2 0.6" rgba="0.45 0.35 0.3 0.8"/>
      </body>

      <body name="wheel_front_left" pos="3.2 2.6 -0.7">
        <joint name="strut_front_left" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="5000" diaginertia="3000 5000 3000"/>
        <geom name="tyre_front_left" type="cylinder" size="1.8 0.6" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
        <site name="hub_front_left"/>
      </body>
      <body name="wheel_front_right" pos="3.2 -2.6 -0.7">
        <joint name="strut_front_right" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="5000" diaginertia="3000 5000 3000"/>
        <geom name="tyre_front_right" type="cylinder" size="1.8 0.6" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
        <site name="hub_front_right"/>
      </body>
      <body name="wheel_rear_left" pos="-2.7 2.3 -0.7">
        <joint name="strut_rear_left" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="8000" diaginertia="5000 8000 5000"/>
        <geom name="tyre_rear_left" type="cylinder" size="1.8 1.1" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
        <site name="hub_rear_left"/>
      </body>
      <body name="wheel_rear_right" pos="-2.7 -2.3 -0.7">
        <joint name="strut_rear_right" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="8000" diaginertia="5000 8000 5000"/>
        <geom name="tyre_rear_right" type="cylinder" size="1.8 1.1" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
        <site name="hub_rear_right"/>
      </body>

      <body name="cab" pos="4.2 2.0 1.2">
        <joint name="cab_heave" type="slide" axis="0 0 1"/>
        <joint name="cab_pitch" type="hinge" axis="0 1 0"/>
        <joint name="cab_roll" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 1.0" mass="4000" diaginertia="4000 4000 3000"/>
        <geom name="cab_shell" type="box" size="1.0 0.9 1.0" pos="0 0 1.0" rgba="0.9 0.9 0.9 0.5"/>
        <body name="seat" pos="0 0 0.9">
          <joint name="seat_heave" type="slide" axis="0 0 1"/>
          <inertial pos="0 0 0" mass="130" diaginertia="5 5 5"/>
          <geom name="seat_cushion" type="box" size="0.25 0.25 0.08" rgba="0.2 0.2 0.6 1"/>
          <site name="seat"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <spatial name="tyre_front_left"><site site="ground_front_left"/><site site="hub_front_left"/></spatial>
    <spatial name="tyre_front_right"><site site="ground_front_right"/><site site="hub_front_right"/></spatial>
    <spatial name="tyre_rear_left"><site site="ground_rear_left"/><site site="hub_rear_left"/></spatial>
    <spatial name="tyre_rear_right"><site site="ground_rear_right"/><site site="hub_rear_right"/></spatial>
  </tendon>

  <actuator>
    <!-- ctrl is the downward force on the bed in N (negative: the shovel holds material up). -->
    <motor name="hislo" site="bed_landing" gear="0 0 -1 0 0 0" ctrllimited="false"/>
  </actuator>

  <sensor>
    <!-- Seat centre-of-mass acceleration in world axes (the source's reference point); MuJoCo
         includes -gravity, which the code removes. -->
    <framelinacc name="seat_accel" objtype="site" objname="seat"/>
    <accelerometer name="seat_pad_accel" site="seat"/>
    <jointpos name="stroke_front_left" joint="strut_front_left"/>
    <jointpos name="stroke_front_right" joint="strut_front_right"/>
    <jointpos name="stroke_rear_left" joint="strut_rear_left"/>
    <jointpos name="stroke_rear_right" joint="strut_rear_right"/>
    <!-- The simulation time at each step's start: a run where MuJoCo met a bad state shows as
         its clock not advancing (MuJoCo resets it to time 0, and rollout stops the run at
         that warning and repeats its last sample to the end). -->
    <clock name="clock"/>
  </sensor>
</mujoco>
