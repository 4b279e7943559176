<mujoco model="delta4_scene">
  <include file="delta4.xml"/>
  <statistic center="0 0 0" extent="0.8"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="0" offwidth="1280" offheight="960"/>
  </visual>
  <worldbody>
    <light name="key" pos="0 -1.5 1.0" dir="0 1 -0.6" directional="true"/>
    <camera name="front" pos="0 -1.8 0" xyaxes="1 0 0  0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
