<!--
  The walking torso: head-arms-trunk as one rigid body with three rotations on a base point that
  follows a prescribed walking hip trajectory.

  Source: C. K. Chow, D. H. Jacobson, "Further Studies of Human Locomotion: Postural Stability
  and Control", Math. Biosci. (1971/72), Sec. 2 (eqs 1-13) and Table 1.  SI units, radians; the
  paper's feet/slugs are converted with posture_mj.units (1 ft = 0.3048 m, 1 slug = 14.5939 kg,
  1 slug ft^2 = 1.35582 kg m^2, g = 32.2 ft/s^2 = 9.81456 m/s^2).

  Default subject: Table 1, cylindrical torso (body weight 130 lb):
    M   = 2.826 slug     = 41.2423697 kg     (torso mass)
    rho = 1.415 ft       = 0.431292 m        (base point to centre of mass)
    a   = 0.46 ft        = 0.140208 m        (body radius)
    I0  = 2.03 slug ft^2 = 2.75231044 kg m^2 (transverse principal moment about the CoM, printed)
    I2  = 0.299 slug ft^2 = 0.405389567 kg m^2 (long-axis principal moment, printed)
    e0  = 2.763 ft       = 0.8421624 m       (height of the base point above the floor, eq 12)
  A uniform cylinder with its base point at one end has length 2 rho = 0.862584 m.

  Frames.  MuJoCo world: x forward (walking direction), y left, z up.  The paper's frame is
  x forward, y up, and z = x cross y, which points to the RIGHT (world -y).  So paper
  (x, y, z) = world (x, z, -y), and h(t) of eq (13) is the displacement toward the right:
  base_y = -h.
    base_x, base_y, base_z : slides (world x, y, z) of the base point, displacement from the
                             rest pose below (m): f(t), -h(t), g(t) - e0.  Prescribed
                             acceleration (posture_mj.base.PrescribedBase): armature 1e12 kg and
                             motor gear 1e12, so ctrl = acceleration (m/s^2).
    theta : hinge about +y (left): positive tilts the long axis toward +x (forward pitch).  In the
            paper it is the rotation "about Oz", with the sign that eq (1) fixes.
    psi   : hinge about the body x axis as rotated by theta: positive tilts the long axis toward
            -y, i.e. toward the paper's +z (roll to the right).
    phi   : hinge about the body's long axis (z here, the paper's y''): self-rotation.
  With these, the CoM is base + rho (sin theta cos psi, cos theta cos psi, sin psi) in the
  paper's frame, eq (1), and the body-axis rates are those of eq (4).

  Edit the subject through posture_mj.load_model("torso", shape=..., self_rotation=..., ...);
  this file is the default, and the tests check that it matches the parameter formulas.
-->
<mujoco model="torso">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81456">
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
    <material name="pelvis" rgba="0.45 0.45 0.5 1"/>
    <material name="trunk" rgba="0.85 0.55 0.3 1"/>
    <material name="skin" rgba="0.9 0.75 0.62 1"/>
    <material name="joint" rgba="0.15 0.15 0.15 1"/>
    <material name="marker" rgba="0.2 0.6 0.3 1"/>
  </asset>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="base_slide">
      <!-- prescribed-acceleration base: see the comment at the top of this file -->
      <joint type="slide" limited="false" armature="1e12" damping="0"/>
    </default>
    <default class="body_hinge">
      <joint type="hinge" limited="false" damping="0" armature="0"/>
    </default>
    <default class="torque">
      <motor gear="1" ctrllimited="false"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="2 -3 4" dir="-0.4 0.6 -0.7" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" class="visual" type="plane" pos="0 0 0" size="0 0 0.05" material="grid"/>
    <camera name="side" mode="trackcom" pos="0 -3.0 1.1" xyaxes="1 0 0 0 0 1"/>
    <camera name="front" mode="trackcom" pos="3.0 0 1.1" xyaxes="0 1 0 0 0 1"/>

    <body name="base" pos="0 0 0.8421624">
      <joint name="base_x" class="base_slide" axis="1 0 0"/>
      <joint name="base_y" class="base_slide" axis="0 1 0"/>
      <joint name="base_z" class="base_slide" axis="0 0 1"/>
      <!-- nominal 1 kg: the base motion is prescribed, its mass does not affect the torso -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="pelvis" class="visual" type="box" pos="0 0 -0.05" size="0.1 0.17 0.05" material="pelvis"/>
      <geom name="leg_left" class="visual" type="capsule" fromto="0 0.09 -0.1 0 0.09 -0.7921624" size="0.06" material="pelvis"/>
      <geom name="leg_right" class="visual" type="capsule" fromto="0 -0.09 -0.1 0 -0.09 -0.7921624" size="0.06" material="pelvis"/>

      <body name="torso" pos="0 0 0">
        <joint name="theta" class="body_hinge" axis="0 1 0"/>
        <joint name="psi" class="body_hinge" axis="1 0 0"/>
        <joint name="phi" class="body_hinge" axis="0 0 1"/>
        <!-- principal moments (I0, I0, I2) about the CoM, long axis = body z -->
        <inertial pos="0 0 0.431292" mass="41.24236970054518" diaginertia="2.7523104351127423 2.7523104351127423 0.4053895665510887"/>
        <geom name="torso_geom" class="visual" type="cylinder" fromto="0 0 0 0 0 0.862584" size="0.140208" material="trunk"/>
        <geom name="base_point" class="visual" type="sphere" pos="0 0 0" size="0.04" material="joint"/>
        <geom name="chest_marker" class="visual" type="box" pos="0.140208 0 0.6038088" size="0.02 0.06 0.06" material="marker"/>
        <geom name="head" class="visual" type="sphere" pos="0 0 0.982584" size="0.1" material="skin"/>
        <site name="com" pos="0 0 0.431292" size="0.02"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = armature: ctrl is the commanded base acceleration (m/s^2), see the header -->
    <motor name="base_x" class="torque" joint="base_x" gear="1e12"/>
    <motor name="base_y" class="torque" joint="base_y" gear="1e12"/>
    <motor name="base_z" class="torque" joint="base_z" gear="1e12"/>
    <!-- the paper's generalised moments M_theta, M_psi, M_phi of eq (7) (N m) -->
    <motor name="theta" class="torque" joint="theta"/>
    <motor name="psi" class="torque" joint="psi"/>
    <motor name="phi" class="torque" joint="phi"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0" qvel="0 0 0 0 0 0" ctrl="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
