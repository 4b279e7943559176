<mujoco model="rotary_platform">
  <compiler angle="radian"/>

  <option timestep="0.0005" tolerance="1e-12" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <size nkey="1"/>

  <worldbody>
    <body name="platform">
      <inertial pos="0 0 0" mass="1" diaginertia="0.005 0.005 0.005"/>
      <joint name="platform_x" type="slide" axis="1 0 0"/>
      <joint name="platform_z" type="slide"/>
      <joint name="platform_phi" axis="0 -1 0"/>
      <geom size="0.025" contype="0" conaffinity="0" rgba="0.8 0.15 0.15 1"/>
      <site name="platform" size="0.008"/>
      <site name="anchor1" size="0.006" pos="0.0565685 0 0.0565685"/>
      <site name="anchor2" size="0.006" pos="-0.0565685 0 0.0565685"/>
      <site name="anchor3" size="0.006" pos="-0.0565685 0 -0.0565685"/>
      <site name="anchor4" size="0.006" pos="0.0565685 0 -0.0565685"/>
    </body>
    <body name="upper1" pos="0.353553 0 0.353553" quat="0.767041 0 0.641598 0">
      <inertial pos="0.15 0 0" mass="0.5" diaginertia="1e-05 0.00375 0.00375"/>
      <joint name="drive1" ref="-1.39316" axis="0 -1 0"/>
      <geom size="0.012 0.15" pos="0.15 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="lower1" pos="0.3 0 0" quat="0.643465 0 0.765475 0">
        <inertial pos="0.175 0 0" mass="0.4" diaginertia="1e-05 0.00408333 0.00408333"/>
        <joint name="elbow1" ref="-1.74356" axis="0 -1 0"/>
        <geom size="0.01 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="leg1_tip" size="0.006" pos="0.35 0 0"/>
      </body>
    </body>
    <body name="upper2" pos="-0.353553 0 0.353553" quat="0.996058 0 -0.0887013 0">
      <inertial pos="0.15 0 0" mass="0.5" diaginertia="1e-05 0.00375 0.00375"/>
      <joint name="drive2" ref="0.177636" axis="0 -1 0"/>
      <geom size="0.012 0.15" pos="0.15 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="lower2" pos="0.3 0 0" quat="0.643465 0 0.765475 0">
        <inertial pos="0.175 0 0" mass="0.4" diaginertia="1e-05 0.00408333 0.00408333"/>
        <joint name="elbow2" ref="-1.74356" axis="0 -1 0"/>
        <geom size="0.01 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="leg2_tip" size="0.006" pos="0.35 0 0"/>
      </body>
    </body>
    <body name="upper3" pos="-0.353553 0 -0.353553" quat="0.641598 0 -0.767041 0">
      <inertial pos="0.15 0 0" mass="0.5" diaginertia="1e-05 0.00375 0.00375"/>
      <joint name="drive3" ref="1.74843" axis="0 -1 0"/>
      <geom size="0.012 0.15" pos="0.15 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="lower3" pos="0.3 0 0" quat="0.643465 0 0.765475 0">
        <inertial pos="0.175 0 0" mass="0.4" diaginertia="1e-05 0.00408333 0.00408333"/>
        <joint name="elbow3" ref="-1.74356" axis="0 -1 0"/>
        <geom size="0.01 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="leg3_tip" size="0.006" pos="0.35 0 0"/>
      </body>
    </body>
    <body name="upper4" pos="0.353553 0 -0.353553" quat="0.0887013 0 0.996058 0">
      <inertial pos="0.15 0 0" mass="0.5" diaginertia="1e-05 0.00375 0.00375"/>
      <joint name="drive4" ref="3.31923" axis="0 -1 0"/>
      <geom size="0.012 0.15" pos="0.15 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.2 0.35 0.7 1"/>
      <body name="lower4" pos="0.3 0 0" quat="0.643465 0 0.765475 0">
        <inertial pos="0.175 0 0" mass="0.4" diaginertia="1e-05 0.00408333 0.00408333"/>
        <joint name="elbow4" ref="-1.74356" axis="0 -1 0"/>
        <geom size="0.01 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.15 1"/>
        <site name="leg4_tip" size="0.006" pos="0.35 0 0"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="loop1" site1="leg1_tip" site2="anchor1" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop2" site1="leg2_tip" site2="anchor2" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop3" site1="leg3_tip" site2="anchor3" solref="0.002" solimp="0.9999 0.9999"/>
    <connect name="loop4" site1="leg4_tip" site2="anchor4" solref="0.002" solimp="0.9999 0.9999"/>
  </equality>

  <actuator>
    <general name="drive1" joint="drive1" ctrlrange="-40 40" ctrllimited="true"/>
    <general name="drive2" joint="drive2" ctrlrange="-40 40" ctrllimited="true"/>
    <general name="drive3" joint="drive3" ctrlrange="-40 40" ctrllimited="true"/>
    <general name="drive4" joint="drive4" ctrlrange="-40 40" ctrllimited="true"/>
  </actuator>

  <keyframe>
    <key name="home"/>
  </keyframe>
</mujoco>
