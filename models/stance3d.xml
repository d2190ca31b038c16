<!--
  3D stance: two legs and the upper body as a closed chain (ankle AP and ML rotations, hip ML
  rotation on each side; 6 joint angles, 2 degrees of freedom).

  Source: M. Hou, M. J. Fagan, N. Vanicek, C. A. Dobson, "Modeling and Control of Anterior-Posterior
  and Medial-Lateral Sways in Standing Posture" (Univ. of Hull), Sec. 2 and 4: D-H frames of
  Table 1, segment data of Chandler et al. (1975) in Tables 2-3 (assembled with eqs 40-43 in
  posture_mj.anthropometry), e = 6 cm, 2 d_l = 17.42 cm, 2 d = 20.32 cm.  SI units, radians.
  Axes: MuJoCo x anterior, y left, z up  (the paper's Y, Z, X).

  Each leg chain ends in HALF the upper body (half mass, half inertia, same CoM and frame); the
  weld `pelvis_closure` joins the halves.  Then MuJoCo's tree mass matrix is the paper's M(q) of
  eq (21) (each chain carries half of the upper body's energy) and the weld force is the paper's
  constraint force: lambda = 0 means what the paper means.

  The qpos of the hinges ARE the paper's angles of eq (1); qpos = 0 is the paper's home position
  (legs oblique by beta0 = asin((d - d_l)/h_l)).  Every body frame is parallel to the world at
  qpos = 0, so each hinge axis below is the D-H z axis of Table 1 at home:
    alpha_u:    z_a = lateral (+y) on both sides (AP sway, positive = anterior lean)
    beta_bar_u: z_f = -x on the left, +x on the right (the +-pi/2 twist of F_f)
    beta_u:     z_h = z_f
  Geometry and segment values are the default subject (Chandler stature 1.721 m); edit it through
  posture_mj.load_model("stance3d", ...).  Constraint solver settings: see models/README.md.
-->
<mujoco model="stance3d">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <!-- tolerance 0: the 1e12 platform armature dominates the solver's convergence scale, so any
       positive tolerance stops it before its first iteration (see models/README.md) -->
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81" tolerance="0">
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
      <joint type="hinge" limited="false" damping="0" armature="0"/>
    </default>
    <default class="base_slide">
      <joint type="slide" limited="false" armature="1e12"/>
    </default>
    <default class="torque">
      <motor gear="1" ctrllimited="false"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="2 -3 4" dir="-0.4 0.6 -0.7" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" class="visual" type="plane" pos="0 0 -0.05" size="0 0 0.05" material="grid"/>
    <camera name="side" mode="trackcom" pos="0 -3.2 0.9" xyaxes="1 0 0 0 0 1"/>
    <camera name="front" mode="trackcom" pos="3.2 0 0.9" xyaxes="0 1 0 0 0 1"/>

    <body name="platform" pos="0 0 0">
      <!-- support platform: prescribed accelerations (posture_mj.base.PrescribedBase) -->
      <joint name="platform_x" class="base_slide" axis="1 0 0"/>
      <joint name="platform_y" class="base_slide" axis="0 1 0"/>
      <inertial pos="0 0 -0.02" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="platform_plate" class="visual" type="box" pos="0 0 -0.025" size="0.45 0.4 0.025" material="platform"/>
      <geom name="foot_l" class="visual" type="box" pos="0.06 0.1016 0.03" size="0.13 0.045 0.03" material="skin"/>
      <geom name="foot_r" class="visual" type="box" pos="0.06 -0.1016 0.03" size="0.13 0.045 0.03" material="skin"/>

      <body name="leg_l" pos="0 0.1016 0.06">
        <joint name="alpha_l" class="body_hinge" axis="0 1 0"/>
        <joint name="beta_bar_l" class="body_hinge" axis="-1 0 0"/>
        <inertial pos="0 -0.009241616897823574 0.5384909057288007" mass="9.21" fullinertia="0.504327787668621 0.5067091939878722 0.029656593680748824 0.0018199287449482974 0.005556047188722475 1.7989331803975135e-06"/>
        <geom name="shank_l" class="visual" type="capsule" fromto="0 -0.000857977 0.0499926 0 -0.00725 0.422443" size="0.045" material="leg"/>
        <geom name="thigh_l" class="visual" type="capsule" fromto="0 -0.00725 0.422443 0 -0.0145 0.844887" size="0.065" material="leg"/>
        <geom name="ankle_l_marker" class="visual" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.025" material="joint"/>
        <site name="ankle_l" pos="0 0 0" size="0.015"/>

        <body name="pelvis_l" pos="0 -0.0145 0.8448865841762432">
          <joint name="beta_l" class="body_hinge" axis="-1 0 0"/>
          <!-- half of the upper body; the visual geoms of the whole upper body hang here -->
          <inertial pos="0 -0.0871 0.31027564799999996" mass="22.34" fullinertia="1.401063960702104 1.2190860167021036 0.3682169440000001 0.1343635 0.0339905 -0.022938499999999994"/>
          <geom name="pelvis" class="visual" type="capsule" fromto="0 0.02 0 0 -0.1942 0" size="0.07" material="trunk"/>
          <geom name="trunk" class="visual" type="capsule" fromto="0 -0.0871 0.09 0 -0.0871 0.415648" size="0.13" material="trunk"/>
          <geom name="head" class="visual" type="sphere" pos="0 -0.0871 0.625648" size="0.1" material="skin"/>
          <geom name="arm_l" class="visual" type="capsule" fromto="0 0.1229 0.465648 0 0.1334 0.015648" size="0.04" material="skin"/>
          <geom name="arm_r" class="visual" type="capsule" fromto="0 -0.2971 0.465648 0 -0.3076 0.015648" size="0.04" material="skin"/>
          <site name="hip_l" pos="0 0 0" size="0.015"/>
          <site name="upper_body_com" pos="0 -0.0871 0.31027564799999996" size="0.02"/>
        </body>
      </body>

      <body name="leg_r" pos="0 -0.1016 0.06">
        <joint name="alpha_r" class="body_hinge" axis="0 1 0"/>
        <joint name="beta_bar_r" class="body_hinge" axis="1 0 0"/>
        <inertial pos="0 0.009241616897823574 0.5384909057288007" mass="9.21" fullinertia="0.504327787668621 0.5067091939878722 0.029656593680748824 -0.0018199287449482974 0.005556047188722475 -1.7989331803975135e-06"/>
        <geom name="shank_r" class="visual" type="capsule" fromto="0 0.000857977 0.0499926 0 0.00725 0.422443" size="0.045" material="leg"/>
        <geom name="thigh_r" class="visual" type="capsule" fromto="0 0.00725 0.422443 0 0.0145 0.844887" size="0.065" material="leg"/>
        <geom name="ankle_r_marker" class="visual" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.025" material="joint"/>
        <site name="ankle_r" pos="0 0 0" size="0.015"/>

        <body name="pelvis_r" pos="0 0.0145 0.8448865841762432">
          <joint name="beta_r" class="body_hinge" axis="1 0 0"/>
          <inertial pos="0 0.0871 0.31027564799999996" mass="22.34" fullinertia="1.401063960702104 1.2190860167021036 0.3682169440000001 0.1343635 0.0339905 -0.022938499999999994"/>
          <site name="hip_r" pos="0 0 0" size="0.015"/>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- closes the leg-pelvis loop, eqs (7)-(11); relative pose taken at qpos0 = home -->
    <weld name="pelvis_closure" body1="pelvis_l" body2="pelvis_r" solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <motor name="platform_x" class="torque" joint="platform_x" gear="1e12"/>
    <motor name="platform_y" class="torque" joint="platform_y" gear="1e12"/>
    <motor name="alpha_l" class="torque" joint="alpha_l"/>
    <motor name="beta_bar_l" class="torque" joint="beta_bar_l"/>
    <motor name="beta_l" class="torque" joint="beta_l"/>
    <motor name="alpha_r" class="torque" joint="alpha_r"/>
    <motor name="beta_bar_r" class="torque" joint="beta_bar_r"/>
    <motor name="beta_r" class="torque" joint="beta_r"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0 0 0" qvel="0 0 0 0 0 0 0 0" ctrl="0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
