<mujoco model="sliding_star">
  <compiler angle="radian"/>

  <option timestep="0.0005" tolerance="1e-12" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <size nkey="1"/>

  <worldbody>
    <geom name="rail1" size="0.012 0.3" pos="-0.2 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail2" size="0.012 0.3" pos="-0.24641 0 -0.373205" quat="0.866025 0 0.5 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail3" size="0.012 0.3" pos="0.44641 0 -0.0267949" quat="0.866025 0 -0.5 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <body name="carriage1" pos="-0.2 0 0.403113">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive1" type="slide" range="0.153113 0.653113" ref="0.403113" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.707107 0 -0.707107 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm1" quat="0.849837 0 0.527046 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm1" ref="-1.11024" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm1_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage2" pos="-0.249106 0 -0.374762">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive2" type="slide" range="0.153113 0.653113" ref="0.403113" axis="-0.866025 0 -0.5" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.258819 0 0.965926 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm2" quat="0.881354 0 -0.472457 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm2" ref="0.984153" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm2_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage3" pos="0.449106 0 -0.0283514">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive3" type="slide" range="0.153113 0.653113" ref="0.403113" axis="0.866025 0 -0.5" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.965926 0 0.258819 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm3" quat="-0.0315172 0 0.999503 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm3" ref="3.07855" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm3_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="platform">
      <inertial pos="0 0 0" mass="0.8" diaginertia="0.001 0.001 0.001"/>
      <joint name="platform_x" type="slide" axis="1 0 0"/>
      <joint name="platform_z" type="slide"/>
      <geom size="0.025" contype="0" conaffinity="0" rgba="0.8 0.15 0.15 1"/>
      <site name="platform" size="0.008"/>
    </body>
  </worldbody>

  <equality>
    <connect name="loop1" site1="arm1_tip" site2="platform" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop2" site1="arm2_tip" site2="platform" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop3" site1="arm3_tip" site2="platform" solref="0.002" solimp="0.9999 0.9999"/>
  </equality>

  <actuator>
    <general name="drive1" joint="drive1" ctrlrange="-150 150" ctrllimited="true"/>
    <general name="drive2" joint="drive2" ctrlrange="-150 150" ctrllimited="true"/>
    <general name="drive3" joint="drive3" ctrlrange="-150 150" ctrllimited="true"/>
  </actuator>

  <keyframe>
    <key name="home"/>
  </keyframe>
</mujoco>
