<!--
  A four-wheel traction cart: a free chassis (x, y, z, roll, pitch, yaw), two axles (front,
  rear) with two wheels each, a suspension spring-damper and a torque motor per wheel.

  Beyond the paper (Friedland, "Aspects of Traction Control", one point-like axle with the
  whole weight): the chassis pitches, so the axle loads change as it accelerates (load
  transfer), and the left and right wheels can see different roads (split-mu).

  Frames: x forward, y to the left, z up. The chassis body's origin is the whole vehicle's
  centre of mass at rest (cg_height above the ground, cg_front behind the front axle); the
  chassis' own inertial is offset so that chassis plus wheels balance there.
  Wheel w in {fl, fr, rl, rr} (front/rear, left/right) is a body with a slide joint
  susp_w (z, stiffness and damping: the suspension, preloaded through springref so that it
  sits at q = 0 under the static load) and a hinge spin_w (y). Collision: a sphere of the
  wheel radius (one contact point), group 3; visual tyres and spokes, group 2.

  The values here are mjtraction.vehicles.Cart4Params() (m = 1 kg in all, L = 0.5 m,
  l_f = 0.2 m, h = 0.15 m, track 0.3 m, r = 0.1 m); mjtraction.vehicles.model.build_cart4
  changes them with mujoco.MjSpec together with the drive (front, rear or all wheels; an
  open differential per driven axle or independent wheel torques), the torque limits
  (ctrlrange), the contact mode and the per-wheel friction of the road.

  Contact settings as models/cart.xml (native friction mode): elliptic cone, impratio 1e6,
  condim 3 wheels, solref (0.005, 1), solimp (0.03, 0.03, 0.001, 0.5, 2); the wheels touch
  the floor only through the explicit pairs of scene4.xml (solreffriction, issue 24).
-->
<mujoco model="traction_cart4">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="Euler" cone="elliptic" impratio="1000000"
          noslip_iterations="0" solver="Newton" tolerance="1e-10" iterations="100"/>

  <default>
    <default class="cart4">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <default class="suspension">
        <joint type="slide" axis="0 0 1" stiffness="500" damping="10"/>
      </default>
      <default class="spin">
        <joint type="hinge" axis="0 1 0"/>
      </default>
      <default class="wheel">
        <geom type="sphere" size="0.1" contype="0" conaffinity="0" condim="3" priority="1"
              friction="0.10193679918450561 0 0" solref="0.005 1" solimp="0.03 0.03 0.001 0.5 2"
              group="3" rgba="0.15 0.15 0.15 0.3"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="tyre">
        <geom type="cylinder" zaxis="0 1 0" size="0.1 0.02" material="tyre" contype="0"
              conaffinity="0" group="2"/>
      </default>
      <default class="spoke">
        <geom type="box" size="0.085 0.002 0.012" material="spoke" contype="0"
              conaffinity="0" group="2"/>
      </default>
      <default class="wheel_motor">
        <motor gear="1" ctrlrange="-1 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="body4" rgba="0.1 0.45 0.8 1"/>
    <material name="axle4" rgba="0.5 0.5 0.5 1"/>
    <material name="spoke" rgba="0.9 0.9 0.9 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
  </asset>

  <worldbody>
    <body name="chassis" pos="0 0 0.15" childclass="cart4">
      <freejoint name="root"/>
      <!-- chassis mass 0.8 kg, offset so that chassis + four 0.05 kg wheels balance at the
           origin: x = 2 m_w (l_r - l_f) / m_c, z = 4 m_w (h - r) / m_c -->
      <inertial pos="0.0125 0 0.0125" mass="0.8" diaginertia="0.006667 0.01733 0.02267"/>
      <site name="imu" pos="0 0 0" size="0.01" group="4"/>
      <camera name="track" mode="trackcom" pos="0 -1.6 0.4" xyaxes="1 0 0 0 0.24 0.97"/>
      <geom name="chassis_box" class="visual" type="box" pos="0 0 0.01" size="0.3 0.09 0.025"
            material="body4"/>
      <geom name="front_axle" class="visual" type="capsule" fromto="0.2 -0.13 -0.05 0.2 0.13 -0.05"
            size="0.008" material="axle4"/>
      <geom name="rear_axle" class="visual" type="capsule" fromto="-0.3 -0.13 -0.05 -0.3 0.13 -0.05"
            size="0.008" material="axle4"/>
      <body name="wheel_fl" pos="0.2 0.15 -0.05">
        <joint name="susp_fl" class="suspension"/>
        <joint name="spin_fl" class="spin"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.0002 0.0002 0.0002"/>
        <geom name="contact_fl" class="wheel"/>
        <geom name="tyre_fl" class="tyre"/>
        <geom name="spoke_fl" class="spoke" pos="0 0.021 0"/>
      </body>
      <body name="wheel_fr" pos="0.2 -0.15 -0.05">
        <joint name="susp_fr" class="suspension"/>
        <joint name="spin_fr" class="spin"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.0002 0.0002 0.0002"/>
        <geom name="contact_fr" class="wheel"/>
        <geom name="tyre_fr" class="tyre"/>
        <geom name="spoke_fr" class="spoke" pos="0 -0.021 0"/>
      </body>
      <body name="wheel_rl" pos="-0.3 0.15 -0.05">
        <joint name="susp_rl" class="suspension"/>
        <joint name="spin_rl" class="spin"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.0002 0.0002 0.0002"/>
        <geom name="contact_rl" class="wheel"/>
        <geom name="tyre_rl" class="tyre"/>
        <geom name="spoke_rl" class="spoke" pos="0 0.021 0"/>
      </body>
      <body name="wheel_rr" pos="-0.3 -0.15 -0.05">
        <joint name="susp_rr" class="suspension"/>
        <joint name="spin_rr" class="spin"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="0.0002 0.0002 0.0002"/>
        <geom name="contact_rr" class="wheel"/>
        <geom name="tyre_rr" class="tyre"/>
        <geom name="spoke_rr" class="spoke" pos="0 -0.021 0"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor_fl" class="wheel_motor" joint="spin_fl"/>
    <motor name="motor_fr" class="wheel_motor" joint="spin_fr"/>
    <motor name="motor_rl" class="wheel_motor" joint="spin_rl"/>
    <motor name="motor_rr" class="wheel_motor" joint="spin_rr"/>
  </actuator>

  <sensor>
    <framepos name="chassis_pos" objtype="site" objname="imu"/>
    <framelinvel name="chassis_vel" objtype="site" objname="imu"/>
    <framequat name="chassis_quat" objtype="site" objname="imu"/>
    <gyro name="chassis_gyro" site="imu"/>
    <accelerometer name="chassis_acc" site="imu"/>
    <jointvel name="spin_vel_fl" joint="spin_fl"/>
    <jointvel name="spin_vel_fr" joint="spin_fr"/>
    <jointvel name="spin_vel_rl" joint="spin_rl"/>
    <jointvel name="spin_vel_rr" joint="spin_rr"/>
    <jointpos name="susp_pos_fl" joint="susp_fl"/>
    <jointpos name="susp_pos_fr" joint="susp_fr"/>
    <jointpos name="susp_pos_rl" joint="susp_rl"/>
    <jointpos name="susp_pos_rr" joint="susp_rr"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.15 1 0 0 0  0 0  0 0  0 0  0 0"/>
  </keyframe>
</mujoco>
