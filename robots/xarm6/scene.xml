<!-- The bare robot scene: the xArm6 on a table top at z = 0 (Menagerie layout: the scene
     includes the robot and adds only its own things). Load through
     robots.xarm6.model.load_scene_model(), which sets the mesh folder. -->
<mujoco model="xarm6 scene">
  <include file="xarm6.xml"/>

  <statistic center="0.35 0 0.25" extent="0.9"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="tabletop" builtin="checker" mark="edge" rgb1="0.62 0.58 0.52"
             rgb2="0.56 0.52 0.47" markrgb="0.7 0.7 0.7" width="300" height="300"/>
    <material name="tabletop" texture="tabletop" texuniform="true" texrepeat="8 8"
              reflectance="0.05"/>
  </asset>

  <worldbody>
    <light pos="0.4 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="table" size="0 0 0.05" type="plane" material="tabletop" friction="0.8 0.005 0.0001"/>
  </worldbody>
</mujoco>
