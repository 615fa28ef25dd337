<!--
  twowheel: a two-wheeled wheel-legged robot (think ETH Ascento, Direct Drive Diablo, DDT Tita).
  This file is the one place the robot's physical parameters live; envs/robot.py and the Lagrange
  model (envs/dynamics.py) read them from the compiled MjModel.

  Parameters (10.0 kg in all), chosen to sit in the range of published ~10 kg wheel-legged robots:
  - base: 7.4 kg box 0.20 x 0.30 x 0.10 m (battery, computer, leg drives), solid-box inertia.
  - legs: telescopic, 0.8 kg each, 0.20 m long, extension 0..0.15 m on a slide joint (d_L, d_R in
    the design notes); a position servo per leg, kp 5000 N/m, kv 150 N s/m, 200 N peak (a ball-screw
    or geared linear drive). Axle height below the base origin: 0.25 m + extension.
  - wheels: 0.5 kg, radius 0.08 m, track 0.36 m, solid-disc inertia; hub motors, 5 N m peak torque
    (a typical quasi-direct-drive BLDC), 0.01 N m s/rad viscous friction.
  Contact: the wheels collide as spheres of the wheel radius (MJX supports sphere against plane,
  height field and box; MJX 3.17 has no cylinder-box or cylinder-height-field collision);
  a flat cylinder is drawn for looks. Only the pairs that matter collide (explicit <pair>s).
  Looks: geoms of class "visual" (hip brackets, the legs' outer sleeves, wheel hubs) join body,
  legs and wheels in pictures. They have no mass (every body states its <inertial>) and collide
  with nothing, so they leave the physics as it is; the checkpoints' model check hashes the file
  without them (envs/robot.py, physics_sha256).
-->
<mujoco model="twowheel">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" iterations="4" ls_iterations="8" cone="elliptic">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="visual">
      <geom group="1" rgba="0.75 0.75 0.8 1"/>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" friction="1.0 0.005 0.0001"/>

    <body name="base" pos="0 0 0.41">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="7.4" diaginertia="0.0617 0.0308 0.0802"/>
      <geom name="base" type="box" size="0.10 0.15 0.05" rgba="0.2 0.45 0.8 1"/>
      <site name="imu" pos="0 0 0"/>
      <camera name="track" pos="0 -1.6 0.2" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>

      <geom class="visual" type="box" pos="0 0.155 -0.03" size="0.03 0.035 0.02"/>
      <geom class="visual" type="cylinder" fromto="0 0.18 -0.01 0 0.18 -0.165" size="0.028" rgba="0.3 0.3 0.35 1"/>
      <body name="leg_L" pos="0 0.18 -0.05">
        <joint name="leg_L" type="slide" axis="0 0 -1" range="0 0.15" damping="1"/>
        <inertial pos="0 0 -0.10" mass="0.8" diaginertia="0.00267 0.00267 0.00016"/>
        <geom class="visual" type="capsule" fromto="0 0 0.08 0 0 -0.20" size="0.02"/>
        <body name="wheel_L" pos="0 0 -0.20">
          <joint name="wheel_L" type="hinge" axis="0 1 0" damping="0.01"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.000838 0.0016 0.000838"/>
          <geom name="wheel_L" type="sphere" size="0.08" rgba="0 0 0 0"/>
          <geom class="visual" type="cylinder" size="0.08 0.015" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="0 1 0"/>
        </body>
      </body>

      <geom class="visual" type="box" pos="0 -0.155 -0.03" size="0.03 0.035 0.02"/>
      <geom class="visual" type="cylinder" fromto="0 -0.18 -0.01 0 -0.18 -0.165" size="0.028" rgba="0.3 0.3 0.35 1"/>
      <body name="leg_R" pos="0 -0.18 -0.05">
        <joint name="leg_R" type="slide" axis="0 0 -1" range="0 0.15" damping="1"/>
        <inertial pos="0 0 -0.10" mass="0.8" diaginertia="0.00267 0.00267 0.00016"/>
        <geom class="visual" type="capsule" fromto="0 0 0.08 0 0 -0.20" size="0.02"/>
        <body name="wheel_R" pos="0 0 -0.20">
          <joint name="wheel_R" type="hinge" axis="0 1 0" damping="0.01"/>
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.000838 0.0016 0.000838"/>
          <geom name="wheel_R" type="sphere" size="0.08" rgba="0 0 0 0"/>
          <geom class="visual" type="cylinder" size="0.08 0.015" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          <geom class="visual" type="cylinder" size="0.03 0.025" zaxis="0 1 0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair name="wheel_L_floor" geom1="wheel_L" geom2="floor" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair name="wheel_R_floor" geom1="wheel_R" geom2="floor" condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    <pair name="base_floor" geom1="base" geom2="floor" condim="3"/>
  </contact>

  <actuator>
    <motor name="wheel_L" joint="wheel_L" ctrlrange="-5 5"/>
    <motor name="wheel_R" joint="wheel_R" ctrlrange="-5 5"/>
    <position name="leg_L" joint="leg_L" kp="5000" kv="150" ctrlrange="0 0.15" forcerange="-200 200"/>
    <position name="leg_R" joint="leg_R" kp="5000" kv="150" ctrlrange="0 0.15" forcerange="-200 200"/>
  </actuator>

  <keyframe>
    <!-- upright, legs at 0.08 m: base height = wheel radius + 0.25 + 0.08 -->
    <key name="upright" qpos="0 0 0.41 1 0 0 0 0.08 0 0.08 0" ctrl="0 0 0.08 0.08"/>
  </keyframe>
</mujoco>
