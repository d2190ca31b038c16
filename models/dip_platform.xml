<!--
  Double inverted pendulum on a horizontally moving platform.

  Source: S. Askarian, A. J. van den Bogert, "Methods for Identification of Feedback Control
  During Standing", Sec. 2, Appendices A and C (Table 4, eq. C-1).  SI units, radians.

  Default subject: body mass M = 85 kg, height H = 1.75 m (Table 4):
    m1 = 0.322 M = 27.37 kg          (legs)      m2 = 0.678 M = 57.63 kg     (head-arms-trunk)
    L1 = 0.53 H  = 0.9275 m          (ankle-hip) L2 = 0.288 H = 0.504 m      (hip-shoulder)
    Lc1 = 0.553 L1 = 0.5129075 m     (see models/README.md: the paper prints 0.523, a misprint)
    Lc2 = 0.626 L2 = 0.315504 m
    J1 = m1 (0.326 L1)^2 = 2.50229111656825 kg m^2    J2 = m2 (0.496 L2)^2 = 3.60141397475328 kg m^2
  Only the moment about y (the sagittal-plane axis) enters the planar dynamics; the other two
  principal moments are set to J and J/10 so that the inertia is a valid rod-like tensor.

  Coordinates: platform = x (m), ankle = theta1 (absolute leg angle), hip = theta2 - theta1.
  Positive angles lean the body toward +x; z is up.

  The platform is a prescribed-acceleration base (posture_mj.base.PrescribedBase): its slide
  joint carries an armature A = 1e12 kg and its motor has gear A, so ctrl = W (m/s^2) produces a
  force A W that swamps the body's reaction (about 1e3 N): the realised platform acceleration
  equals W to about 1e-10 relative.  The gear, not ctrl, is large because MuJoCo rejects |ctrl|
  above 1e10 as unstable.  Do not change the armature without re-running the tests.

  Edit this subject through posture_mj.load_model("dip_platform", body_mass=..., ...); this file is
  the default, and the tests check that it matches the parameter formulas.
-->
<mujoco model="dip_platform">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.1 0.12 0.16" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.25 0.28" rgb2="0.28 0.31 0.34" width="300" height="300" mark="edge" markrgb="0.4 0.43 0.46"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="platform" rgba="0.45 0.45 0.5 1"/>
    <material name="leg" rgba="0.25 0.45 0.75 1"/>
    <material name="trunk" rgba="0.85 0.55 0.3 1"/>
    <material name="skin" rgba="0.9 0.75 0.62 1"/>
    <material name="joint" rgba="0.15 0.15 0.15 1"/>
  </asset>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="body_hinge">
      <joint type="hinge" axis="0 1 0" limited="false" damping="0" armature="0"/>
    </default>
    <default class="torque">
      <motor gear="1" ctrllimited="false"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="2 -3 4" dir="-0.4 0.6 -0.7" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" class="visual" type="plane" pos="0 0 -0.05" size="0 0 0.05" material="grid"/>
    <camera name="side" mode="trackcom" pos="0 -3.0 0.9" xyaxes="1 0 0 0 0 1"/>
    <camera name="front" mode="trackcom" pos="3.0 0 0.9" xyaxes="0 1 0 0 0 1"/>

    <body name="platform" pos="0 0 0">
      <!-- prescribed-acceleration base: see the comment at the top of this file -->
      <joint name="platform" type="slide" axis="1 0 0" limited="false" armature="1e12"/>
      <inertial pos="0 0 -0.02" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="platform_plate" class="visual" type="box" pos="0 0 -0.025" size="0.45 0.35 0.025" material="platform"/>
      <geom name="foot" class="visual" type="box" pos="0.06 0 0.02" size="0.13 0.05 0.02" material="skin"/>

      <body name="leg" pos="0 0 0">
        <joint name="ankle" class="body_hinge"/>
        <inertial pos="0 0 0.5129075000000001" mass="27.37" diaginertia="2.50229111656825 2.50229111656825 0.250229111656825"/>
        <geom name="leg_geom" class="visual" type="capsule" fromto="0 0 0.06 0 0 0.8675" size="0.065" material="leg"/>
        <geom name="ankle_marker" class="visual" type="cylinder" fromto="0 -0.08 0 0 0.08 0" size="0.03" material="joint"/>

        <body name="trunk" pos="0 0 0.9275">
          <joint name="hip" class="body_hinge"/>
          <inertial pos="0 0 0.315504" mass="57.63" diaginertia="3.6014139747532803 3.6014139747532803 0.36014139747532803"/>
          <geom name="trunk_geom" class="visual" type="capsule" fromto="0 0 0.08 0 0 0.424" size="0.12" material="trunk"/>
          <geom name="hip_marker" class="visual" type="cylinder" fromto="0 -0.14 0 0 0.14 0" size="0.03" material="joint"/>
          <geom name="head" class="visual" type="sphere" pos="0 0 0.624" size="0.1" material="skin"/>
          <site name="shoulder" pos="0 0 0.504" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = armature: ctrl is the commanded platform acceleration W (m/s^2), see the header -->
    <motor name="platform" class="torque" joint="platform" gear="1e12"/>
    <motor name="ankle" class="torque" joint="ankle"/>
    <motor name="hip" class="torque" joint="hip"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0" qvel="0 0 0" ctrl="0 0 0"/>
  </keyframe>
</mujoco>
