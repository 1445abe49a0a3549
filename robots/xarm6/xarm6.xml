<!--
  UFACTORY xArm6 with the xArm Gripper, written for teleograsp (see README.md in this folder).

  Kinematics, joint limits and inertials follow pybullet_data/xarm/xarm6_with_gripper.urdf.
  Meshes are NOT in this repository: robots/xarm6/model.py points the spec's meshdir at the
  pybullet wheel's pybullet_data/xarm/ folder at run time, so load this file through
  robots.xarm6.model.load_arm_spec() (or load_scene_model()) rather than directly.
-->
<mujoco model="xarm6">
  <compiler angle="radian" autolimits="true" balanceinertia="true"/>

  <!-- noslip_iterations: MuJoCo's soft friction lets a contact under a sustained tangential
       load creep (a pinched ball crept 17 mm down the pads in 3.6 s and squeezed out); the
       noslip post-pass removes that creep, so a grasp holds while |f_t| < mu f_n. -->
  <option integrator="implicitfast" cone="elliptic" impratio="10" timestep="0.002"
          noslip_iterations="5"/>

  <default>
    <default class="xarm6">
      <geom type="mesh"/>
      <joint damping="1.0" armature="0.1" frictionloss="0.1" actuatorgravcomp="true"/>
      <position inheritrange="1" dampratio="1"/>
      <default class="size1">
        <joint armature="0.12"/>
        <position kp="3000" forcerange="-50 50"/>
      </default>
      <default class="size2">
        <joint armature="0.06"/>
        <position kp="2000" forcerange="-32 32"/>
      </default>
      <default class="size3">
        <joint armature="0.03"/>
        <position kp="1000" forcerange="-20 20"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" contype="1" conaffinity="1" density="0"/>
      </default>
      <default class="driver">
        <joint range="0 0.85" armature="0.005" damping="0.05" frictionloss="0"
               actuatorgravcomp="false"/>
      </default>
      <default class="follower">
        <joint armature="0.001" damping="0.01" frictionloss="0" actuatorgravcomp="false"/>
      </default>
      <default class="pad">
        <!-- Finger pads: boxes on the flat inner face of each finger mesh, highest priority so
             their friction and stiffness decide every pad contact. -->
        <geom type="box" group="3" contype="1" conaffinity="1" density="0" priority="1"
              condim="4" friction="1.2 0.02 0.0001" solref="0.004 1"
              solimp="0.95 0.99 0.001 0.5 2" rgba="0.2 0.2 0.2 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="white" rgba="1 1 1 1"/>
    <material name="silver" rgba="0.753 0.753 0.753 1"/>
    <material name="gray" rgba="0.55 0.55 0.57 1"/>

    <mesh name="base_v" file="xarm_description/meshes/xarm6/visual/base.stl"/>
    <mesh name="link1_v" file="xarm_description/meshes/xarm6/visual/link1.stl"/>
    <mesh name="link2_v" file="xarm_description/meshes/xarm6/visual/link2.stl"/>
    <mesh name="link3_v" file="xarm_description/meshes/xarm6/visual/link3.stl"/>
    <mesh name="link4_v" file="xarm_description/meshes/xarm6/visual/link4.stl"/>
    <mesh name="link5_v" file="xarm_description/meshes/xarm6/visual/link5.stl"/>
    <mesh name="link6_v" file="xarm_description/meshes/xarm6/visual/link6.stl"/>
    <mesh name="base_c" file="xarm_description/meshes/xarm6/collision/base_vhacd.obj"/>
    <mesh name="link1_c" file="xarm_description/meshes/xarm6/collision/link1_vhacd.obj"/>
    <mesh name="link2_c" file="xarm_description/meshes/xarm6/collision/link2_vhacd2.obj"/>
    <mesh name="link3_c" file="xarm_description/meshes/xarm6/collision/link3_vhacd.obj"/>
    <mesh name="link4_c" file="xarm_description/meshes/xarm6/collision/link4_vhacd.obj"/>
    <mesh name="link5_c" file="xarm_description/meshes/xarm6/collision/link5_vhacd.obj"/>
    <mesh name="link6_c" file="xarm_description/meshes/xarm6/collision/link6_vhacd.obj"/>

    <mesh name="gripper_base" file="xarm_gripper/meshes/base_link.STL"/>
    <mesh name="left_outer_knuckle" file="xarm_gripper/meshes/left_outer_knuckle.STL"/>
    <mesh name="left_finger" file="xarm_gripper/meshes/left_finger.STL"/>
    <mesh name="left_inner_knuckle" file="xarm_gripper/meshes/left_inner_knuckle.STL"/>
    <mesh name="right_outer_knuckle" file="xarm_gripper/meshes/right_outer_knuckle.STL"/>
    <mesh name="right_finger" file="xarm_gripper/meshes/right_finger.STL"/>
    <mesh name="right_inner_knuckle" file="xarm_gripper/meshes/right_inner_knuckle.STL"/>
  </asset>

  <worldbody>
    <body name="link_base" childclass="xarm6">
      <inertial pos="0 0 0.09103" mass="2.7"
                fullinertia="0.00494875 0.00494174 0.002219 -3.5e-06 1.25e-05 1.67e-06"/>
      <geom class="visual" mesh="base_v" material="white"/>
      <geom class="collision" mesh="base_c"/>
      <body name="link1" pos="0 0 0.267" gravcomp="1">
        <inertial pos="-0.002 0.02692 -0.01332" mass="2.16"
                  fullinertia="0.00539427 0.0048979 0.00311573 1.095e-05 1.635e-06 0.000793"/>
        <joint name="joint1" class="size1" axis="0 0 1" range="-6.28318530718 6.28318530718"/>
        <geom class="visual" mesh="link1_v" material="white"/>
        <geom class="collision" mesh="link1_c"/>
        <body name="link2" euler="-1.5708 0 0" gravcomp="1">
          <inertial pos="0.03531 -0.21398 0.03386" mass="1.71"
                    fullinertia="0.0248674 0.00485548 0.02387827 -0.00430651 -0.00067797 0.00457245"/>
          <joint name="joint2" class="size1" axis="0 0 1" range="-2.059 2.0944"/>
          <geom class="visual" mesh="link2_v" material="white"/>
          <geom class="collision" mesh="link2_c"/>
          <body name="link3" pos="0.0535 -0.2845 0" gravcomp="1">
            <inertial pos="0.06781 0.10749 0.01457" mass="1.384"
                      fullinertia="0.0053694 0.0032423 0.00501731 0.0014185 -0.00092094 -0.00169178"/>
            <joint name="joint3" class="size2" axis="0 0 1" range="-3.927 0.19198"/>
            <geom class="visual" mesh="link3_v" material="white"/>
            <geom class="collision" mesh="link3_c"/>
            <body name="link4" pos="0.0775 0.3425 0" euler="-1.5708 0 0" gravcomp="1">
              <inertial pos="-0.00021 0.02578 -0.02538" mass="1.115"
                        fullinertia="0.00439263 0.0040077 0.00110321 5.028e-05 1.374e-05 0.00045338"/>
              <joint name="joint4" class="size2" axis="0 0 1" range="-6.28318530718 6.28318530718"/>
              <geom class="visual" mesh="link4_v" material="white"/>
              <geom class="collision" mesh="link4_c"/>
              <body name="link5" euler="1.5708 0 0" gravcomp="1">
                <inertial pos="0.05428 0.01781 0.00543" mass="1.275"
                          fullinertia="0.001202758 0.0022876 0.0026866 0.000492428 -0.00039147 -0.0001235"/>
                <joint name="joint5" class="size2" axis="0 0 1" range="-1.69297 3.14159265359"/>
                <geom class="visual" mesh="link5_v" material="white"/>
                <geom class="collision" mesh="link5_c"/>
                <body name="link6" pos="0.076 0.097 0" euler="-1.5708 0 0" gravcomp="1">
                  <inertial pos="0 0.00064 -0.00952" mass="0.1096"
                            fullinertia="4.5293e-05 4.8111e-05 7.9715e-05 0 0 0"/>
                  <joint name="joint6" class="size3" axis="0 0 1" range="-6.28318530718 6.28318530718"/>
                  <geom class="visual" mesh="link6_v" material="silver"/>
                  <geom class="collision" mesh="link6_c"/>
                  <!-- TCP between the fingertips: constants.T_LINK6_TCP (z = approach,
                       x = closing axis = link6 y). -->
                  <site name="tcp" pos="0 0 0.172" quat="0.70710678 0 0 0.70710678" size="0.004"
                        rgba="1 0 0 0.6" group="4"/>
                  <!-- Wrist RealSense D435i: constants.T_LINK6_CAMERA turned 180 deg about its
                       x (MuJoCo cameras look along -z, y up). fovy of D435I_640x480. -->
                  <camera name="wrist_camera" pos="0.075 0 0.03" quat="0 0.70710678 0.70710678 0"
                          fovy="42.6358" resolution="640 480"/>
                  <!-- The D435i's housing (90 x 25 x 25 mm), behind the optical centre. -->
                  <geom name="wrist_camera_housing" class="visual" type="box"
                        pos="0.075 0 0.017" size="0.0125 0.045 0.0125" material="gray"/>
                  <geom class="collision" type="box" pos="0.075 0 0.017" size="0.0125 0.045 0.0125"/>
                  <geom name="wrist_camera_bracket" class="visual" type="box" pos="0.05 0 0.017"
                        size="0.0135 0.015 0.003" material="gray"/>
                  <body name="xarm_gripper_base_link" gravcomp="1">
                    <inertial pos="-0.00065489 -0.0018497 0.048028" mass="0.54156"
                              fullinertia="0.00047106 0.00033072 0.00025642 3.9292e-07 2.6537e-06 -1.0975e-05"/>
                    <geom class="visual" mesh="gripper_base" material="white"/>
                    <geom class="collision" mesh="gripper_base"/>
                    <body name="left_outer_knuckle" pos="0 0.035 0.059098" gravcomp="1">
                      <inertial pos="0 0.021559 0.015181" mass="0.033618"
                                fullinertia="1.9111e-05 6.6256e-06 1.3185e-05 0 0 -7.3008e-06"/>
                      <joint name="drive_joint" class="driver" axis="1 0 0"/>
                      <geom class="visual" mesh="left_outer_knuckle" material="silver"/>
                      <geom class="collision" type="capsule" fromto="0 0.004 0.005 0 0.0355 0.042"
                            size="0.006"/>
                      <body name="left_finger" pos="0 0.035465 0.042039" gravcomp="1">
                        <inertial pos="0 -0.016413 0.029258" mass="0.048304"
                                  fullinertia="1.7493e-05 1.7225e-05 5.1466e-06 0 0 4.6433e-06"/>
                        <joint name="left_finger_joint" class="follower" axis="-1 0 0"/>
                        <geom class="visual" mesh="left_finger" material="silver"/>
                        <geom class="collision" type="capsule" fromto="0 -0.002 0.002 0 -0.016 0.018"
                              size="0.005"/>
                        <geom name="left_pad" class="pad" pos="0 -0.019 0.041" size="0.0145 0.007 0.02"/>
                      </body>
                    </body>
                    <body name="left_inner_knuckle" pos="0 0.02 0.074098" gravcomp="1">
                      <inertial pos="1.866e-06 0.022047 0.026133" mass="0.023013"
                                fullinertia="6.0949e-06 6.0196e-06 5.0786e-06 6.0665e-11 7.191e-11 -2.7532e-06"/>
                      <joint name="left_inner_knuckle_joint" class="follower" axis="1 0 0"/>
                      <geom class="visual" mesh="left_inner_knuckle" material="silver"/>
                      <geom class="collision" type="capsule" fromto="0 0.004 0.005 0 0.0335 0.040"
                            size="0.006"/>
                    </body>
                    <body name="right_outer_knuckle" pos="0 -0.035 0.059098" gravcomp="1">
                      <inertial pos="0 -0.021559 0.015181" mass="0.033618"
                                fullinertia="1.9111e-05 6.6256e-06 1.3185e-05 0 0 7.3008e-06"/>
                      <joint name="right_outer_knuckle_joint" class="driver" axis="-1 0 0"/>
                      <geom class="visual" mesh="right_outer_knuckle" material="silver"/>
                      <geom class="collision" type="capsule" fromto="0 -0.004 0.005 0 -0.0355 0.042"
                            size="0.006"/>
                      <body name="right_finger" pos="0 -0.035465 0.042039" gravcomp="1">
                        <inertial pos="0 0.016413 0.029258" mass="0.048304"
                                  fullinertia="1.7493e-05 1.7225e-05 5.1466e-06 0 0 -4.6435e-06"/>
                        <joint name="right_finger_joint" class="follower" axis="1 0 0"/>
                        <geom class="visual" mesh="right_finger" material="silver"/>
                        <geom class="collision" type="capsule" fromto="0 0.002 0.002 0 0.016 0.018"
                              size="0.005"/>
                        <geom name="right_pad" class="pad" pos="0 0.019 0.041" size="0.0145 0.007 0.02"/>
                      </body>
                    </body>
                    <body name="right_inner_knuckle" pos="0 -0.02 0.074098" gravcomp="1">
                      <inertial pos="1.866e-06 -0.022047 0.026133" mass="0.023013"
                                fullinertia="6.0949e-06 6.0197e-06 5.0784e-06 -6.0665e-11 7.191e-11 2.7531e-06"/>
                      <joint name="right_inner_knuckle_joint" class="follower" axis="-1 0 0"/>
                      <geom class="visual" mesh="right_inner_knuckle" material="silver"/>
                      <geom class="collision" type="capsule" fromto="0 -0.004 0.005 0 -0.0335 0.040"
                            size="0.006"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="link_base" body2="link1"/>
    <exclude body1="link_base" body2="link2"/>
    <exclude body1="link1" body2="link3"/>
    <exclude body1="link3" body2="link5"/>
    <exclude body1="link4" body2="link6"/>
    <exclude body1="link5" body2="xarm_gripper_base_link"/>
    <!-- The gripper linkage: its closed loops touch by construction. -->
    <exclude body1="xarm_gripper_base_link" body2="left_finger"/>
    <exclude body1="xarm_gripper_base_link" body2="right_finger"/>
    <exclude body1="left_inner_knuckle" body2="left_finger"/>
    <exclude body1="right_inner_knuckle" body2="right_finger"/>
    <exclude body1="left_inner_knuckle" body2="left_outer_knuckle"/>
    <exclude body1="right_inner_knuckle" body2="right_outer_knuckle"/>
    <exclude body1="link6" body2="left_outer_knuckle"/>
    <exclude body1="link6" body2="right_outer_knuckle"/>
    <exclude body1="link6" body2="left_inner_knuckle"/>
    <exclude body1="link6" body2="right_inner_knuckle"/>
  </contact>

  <tendon>
    <!-- Mean of the two driver angles: the gripper's single actuated coordinate (rad). -->
    <fixed name="split">
      <joint joint="drive_joint" coef="0.5"/>
      <joint joint="right_outer_knuckle_joint" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <!-- The URDF's mimic joints (multiplier 1): one degree of freedom, parallel fingers. -->
    <joint name="mimic_right_outer" joint1="right_outer_knuckle_joint" joint2="drive_joint"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
    <joint name="mimic_left_finger" joint1="left_finger_joint" joint2="drive_joint"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
    <joint name="mimic_left_inner" joint1="left_inner_knuckle_joint" joint2="drive_joint"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
    <joint name="mimic_right_finger" joint1="right_finger_joint" joint2="right_outer_knuckle_joint"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
    <joint name="mimic_right_inner" joint1="right_inner_knuckle_joint" joint2="right_outer_knuckle_joint"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>

  <actuator>
    <position name="joint1" joint="joint1" class="size1"/>
    <position name="joint2" joint="joint2" class="size1"/>
    <position name="joint3" joint="joint3" class="size2"/>
    <position name="joint4" joint="joint4" class="size2"/>
    <position name="joint5" joint="joint5" class="size2"/>
    <position name="joint6" joint="joint6" class="size3"/>
    <!-- Gripper: a force-limited position servo on the driver angle (0 = open, 0.85 = closed).
         |force| <= 5.4 N m on the driver is a grip force of about 50 N per pad
         (F = tau / |d width / d drive|, |d width / d drive| ~ 0.108 m/rad). MujocoArm rescales
         the force range every step so the grip force equals the commanded force exactly. -->
    <general name="gripper" tendon="split" ctrlrange="0 0.85" forcerange="-5.4 5.4"
             gainprm="200" biasprm="0 -200 -3" biastype="affine"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.5 -0.6 0 1.1 0 0 0 0 0 0 0"
         ctrl="0 -0.5 -0.6 0 1.1 0 0"/>
  </keyframe>
</mujoco>
