<!--
  Scene for the Sliding Star robot: the robot, a back plate marking the x-z plane,
  lights and a camera looking along +y at the plane of motion.
-->
<mujoco model="sliding_star_scene">
  <include file="sliding_star.xml"/>

  <statistic center="0 0 0" extent="0.8"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="0" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.85 0.85 0.85"
             width="300" height="300" mark="edge" markrgb="0.7 0.7 0.7"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -1.5 1.0" dir="0 1 -0.6" directional="true"/>
    <!-- Back plate in the x-z plane, 5 cm behind the mechanism; visual only. -->
    <geom name="backplate" type="box" pos="0 0.05 0" size="0.8 0.005 0.8" material="grid"
          contype="0" conaffinity="0" group="1"/>
    <camera name="front" pos="0 -1.8 0" xyaxes="1 0 0  0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
