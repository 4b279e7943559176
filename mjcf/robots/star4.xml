<mujoco model="star4">
  <compiler angle="radian"/>

  <option timestep="0.0005" tolerance="1e-12" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <size nkey="1"/>

  <worldbody>
    <geom name="rail1" size="0.012 0.3" pos="0.141421 0 0.424264" quat="0.382683 0 -0.92388 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail2" size="0.012 0.3" pos="-0.424264 0 0.141421" quat="0.382683 0 0.92388 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail3" size="0.012 0.3" pos="-0.141421 0 -0.424264" quat="0.92388 0 0.382683 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail4" size="0.012 0.3" pos="0.424264 0 -0.141421" quat="0.92388 0 -0.382683 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <body name="carriage1" pos="0.143623 0 0.426465">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive1" type="slide" range="0.153113 0.653113" ref="0.403113" axis="0.707107 0 0.707107" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.92388 0 -0.382683 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm1" quat="0.583455 0 0.812146 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm1" ref="-1.89564" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm1_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage2" pos="-0.426465 0 0.143623">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive2" type="slide" range="0.153113 0.653113" ref="0.403113" axis="-0.707107 0 0.707107" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="-0.382683 0 0.92388 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm2" quat="0.986839 0 0.161709 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm2" ref="-0.324844" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm2_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage3" pos="-0.143623 0 -0.426465">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive3" type="slide" range="0.153113 0.653113" ref="0.403113" axis="-0.707107 0 -0.707107" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.382683 0 0.92388 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm3" quat="0.812146 0 -0.583455 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm3" ref="1.24595" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm3_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage4" pos="0.426465 0 -0.143623">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive4" type="slide" range="0.153113 0.653113" ref="0.403113" axis="0.707107 0 -0.707107" limited="true"/>
      <geom size="0.04 0.03 0.025" quat="0.92388 0 0.382683 0" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm4" quat="-0.161709 0 0.986839 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="1e-05 0.010125 0.010125"/>
        <joint name="arm4" ref="2.81675" axis="0 -1 0"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm4_tip" size="0.006" pos="0.45 0 0"/>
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
    <connect name="loop4" site1="arm4_tip" site2="platform" solref="0.002" solimp="0.9999 0.9999"/>
  </equality>

  <actuator>
    <general name="drive1" joint="drive1" ctrlrange="-150 150" ctrllimited="true"/>
    <general name="drive2" joint="drive2" ctrlrange="-150 150" ctrllimited="true"/>
    <general name="drive3" joint="drive3" ctrlrange="-150 150" ctrllimited="true"/>
    <general name="drive4" joint="drive4" ctrlrange="-150 150" ctrllimited="true"/>
  </actuator>

  <keyframe>
    <key name="home"/>
  </keyframe>
</mujoco>
