<!--
  A template for your own robot: a planar 3-RR parallel mechanism in the x-z plane (z up).
  Three legs of two links each hang from bases on a circle of 0.3 m; a rotary drive turns the
  first link of each leg; the three legs' tips meet at the tool point, the robot's output.
  Two degrees of freedom (x, z of the tool), three drives: one drive more than it needs.

  What the testbed needs (docs/own_robot.md; check with `sliding-star robots check`):
  - hinges and slides only; each loop cut at one joint and closed by an equality
    (<connect> here: leg 1 carries the tool, legs 2 and 3 end in a point tied to it);
  - one actuator per drive on its joint, with a symmetric ctrlrange (its largest force or torque);
  - the loops closed at home: the keyframe "home" (else qpos0) within 0.1 mm;
  - the outputs: a site (`output_site = "tool"`, `outputs = ["x", "z"]` in the scenario) or
    platform joints platform_x, platform_y, platform_z, platform_phi.
  The solver settings below keep the loops tight (a few nanometres under gravity).
-->
<mujoco model="rr3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="RK4" solver="Newton" tolerance="1e-12" iterations="100">
    <flag contact="disable"/>
  </option>

  <default>
    <joint axis="0 -1 0"/>                       <!-- every hinge turns in the x-z plane -->
    <geom contype="0" conaffinity="0"/>
    <equality solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </default>

  <worldbody>
    <!-- Leg 1: base at (0, 0.3); its lower link carries the tool body. Each body's euler angle
         (about y; -angle turns x towards +z) is the link's pose at home, so home is qpos = 0. -->
    <body name="upper1" pos="0 0 0.3" euler="0 0.597406417 0">
      <joint name="drive1"/>
      <inertial pos="0.1 0 0" mass="0.4" diaginertia="1e-5 0.001333333 0.001333333"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" rgba="0.2 0.35 0.7 1"/>
      <body name="lower1" pos="0.2 0 0" euler="0 1.696124158 0">
        <joint name="elbow1"/>
        <inertial pos="0.125 0 0" mass="0.3" diaginertia="1e-5 0.0015625 0.0015625"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.008" rgba="0.85 0.55 0.15 1"/>
        <body name="tool" pos="0.25 0 0">
          <inertial pos="0 0 0" mass="0.5" diaginertia="1e-4 1e-4 1e-4"/>
          <geom type="sphere" size="0.02" rgba="0.8 0.15 0.15 1"/>
          <site name="tool"/>                    <!-- the output: output_site = "tool" -->
        </body>
      </body>
    </body>
    <!-- Leg 2: base at (-0.2598, -0.15) -->
    <body name="upper2" pos="-0.259807621 0 -0.15" euler="0 -1.496988686 0">
      <joint name="drive2"/>
      <inertial pos="0.1 0 0" mass="0.4" diaginertia="1e-5 0.001333333 0.001333333"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" rgba="0.2 0.35 0.7 1"/>
      <body name="lower2" pos="0.2 0 0" euler="0 1.696124158 0">
        <joint name="elbow2"/>
        <inertial pos="0.125 0 0" mass="0.3" diaginertia="1e-5 0.0015625 0.0015625"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.008" rgba="0.85 0.55 0.15 1"/>
        <site name="tip2" pos="0.25 0 0"/>
      </body>
    </body>
    <!-- Leg 3: base at (0.2598, -0.15) -->
    <body name="upper3" pos="0.259807621 0 -0.15" euler="0 -3.591383788 0">
      <joint name="drive3"/>
      <inertial pos="0.1 0 0" mass="0.4" diaginertia="1e-5 0.001333333 0.001333333"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" rgba="0.2 0.35 0.7 1"/>
      <body name="lower3" pos="0.2 0 0" euler="0 1.696124158 0">
        <joint name="elbow3"/>
        <inertial pos="0.125 0 0" mass="0.3" diaginertia="1e-5 0.0015625 0.0015625"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.008" rgba="0.85 0.55 0.15 1"/>
        <site name="tip3" pos="0.25 0 0"/>
      </body>
    </body>
  </worldbody>

  <!-- The loops: legs 2 and 3 end at the tool point -->
  <equality>
    <connect name="loop2" site1="tip2" site2="tool"/>
    <connect name="loop3" site1="tip3" site2="tool"/>
  </equality>

  <!-- The drives: torque motors on the base joints, at most 30 N m each -->
  <actuator>
    <motor name="drive1" joint="drive1" ctrlrange="-30 30"/>
    <motor name="drive2" joint="drive2" ctrlrange="-30 30"/>
    <motor name="drive3" joint="drive3" ctrlrange="-30 30"/>
  </actuator>

  <!-- Home: every joint at 0 (the bodies' frames above are the home pose) -->
  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
