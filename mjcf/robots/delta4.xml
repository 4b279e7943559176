<mujoco model="delta4">
  <compiler angle="radian"/>

  <option timestep="0.0005" tolerance="1e-12" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <size nkey="1"/>

  <worldbody>
    <geom name="rail1" size="0.012 0.25" pos="0.268701 0.268701 0.33541" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail2" size="0.012 0.25" pos="-0.268701 0.268701 0.33541" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail3" size="0.012 0.25" pos="-0.268701 -0.268701 0.33541" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <geom name="rail4" size="0.012 0.25" pos="0.268701 -0.268701 0.33541" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.55 0.57 0.6 1"/>
    <body name="platform">
      <inertial pos="0 0 0" mass="0.8" diaginertia="0.001 0.001 0.001"/>
      <joint name="platform_x" type="slide" axis="1 0 0"/>
      <joint name="platform_y" type="slide" axis="0 1 0"/>
      <joint name="platform_z" type="slide"/>
      <geom size="0.025" contype="0" conaffinity="0" rgba="0.8 0.15 0.15 1"/>
      <site name="platform" size="0.008"/>
      <site name="anchor1" size="0.006" pos="0.0565685 0.0565685 0"/>
      <site name="anchor2" size="0.006" pos="-0.0565685 0.0565685 0"/>
      <site name="anchor3" size="0.006" pos="-0.0565685 -0.0565685 0"/>
      <site name="anchor4" size="0.006" pos="0.0565685 -0.0565685 0"/>
    </body>
    <body name="carriage1" pos="0.268701 0.268701 0.33541">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive1" type="slide" range="0.13541 0.53541" ref="0.33541" limited="true"/>
      <geom size="0.03 0.03 0.04" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm1" quat="0.377172 -0.349341 0.843383 0.15623">
        <inertial pos="0.225 0 0" mass="0.3" diaginertia="1e-05 0.0050625 0.0050625"/>
        <joint name="arm1_swing" axis="0 1 0"/>
        <joint name="arm1_tilt"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm1_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage2" pos="-0.268701 0.268701 0.33541">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive2" type="slide" range="0.13541 0.53541" ref="0.33541" limited="true"/>
      <geom size="0.03 0.03 0.04" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm2" quat="-0.15623 0.843383 -0.349341 -0.377172">
        <inertial pos="0.225 0 0" mass="0.3" diaginertia="1e-05 0.0050625 0.0050625"/>
        <joint name="arm2_swing" axis="0 1 0"/>
        <joint name="arm2_tilt"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm2_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage3" pos="-0.268701 -0.268701 0.33541">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive3" type="slide" range="0.13541 0.53541" ref="0.33541" limited="true"/>
      <geom size="0.03 0.03 0.04" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm3" quat="0.15623 0.843383 0.349341 -0.377172">
        <inertial pos="0.225 0 0" mass="0.3" diaginertia="1e-05 0.0050625 0.0050625"/>
        <joint name="arm3_swing" axis="0 1 0"/>
        <joint name="arm3_tilt"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm3_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
    <body name="carriage4" pos="0.268701 -0.268701 0.33541">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive4" type="slide" range="0.13541 0.53541" ref="0.33541" limited="true"/>
      <geom size="0.03 0.03 0.04" type="box" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="arm4" quat="0.377172 0.349341 0.843383 -0.15623">
        <inertial pos="0.225 0 0" mass="0.3" diaginertia="1e-05 0.0050625 0.0050625"/>
        <joint name="arm4_swing" axis="0 1 0"/>
        <joint name="arm4_tilt"/>
        <geom size="0.01 0.225" pos="0.225 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="arm4_tip" size="0.006" pos="0.45 0 0"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="loop1" site1="arm1_tip" site2="anchor1" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop2" site1="arm2_tip" site2="anchor2" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop3" site1="arm3_tip" site2="anchor3" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop4" site1="arm4_tip" site2="anchor4" solref="0.002" solimp="0.9999 0.9999"/>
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
