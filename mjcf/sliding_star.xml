<!--
  Sliding Star: a vertical planar parallel robot with redundant actuation.

  Three linear guides in a star (directions 90, 210 and 330 degrees in the x-z plane),
  each offset sideways from the ray through the origin by d = 0.20 m. Each guide carries a
  carriage on a prismatic joint (the drive); each carriage holds a rigid arm of length
  0.45 m on a revolute joint; the three arm tips meet the platform point on revolute joints.
  The platform moves in x and z (2 DOF) and is driven by 3 drives: redundancy 1.

  The closed loops are cut at the platform: the platform sits on two slide joints
  (platform_x, platform_z), the three legs are open chains carriage -> arm, and each arm tip is
  tied to the platform point by a <connect> equality (loop1..loop3).

  Conventions (see mjcf/README.md): SI units, angles in radians, plane x-z with z up,
  every hinge axis is -y so that joint angles grow counter-clockwise from +x towards +z.
  Joint `ref` values are the home configuration (platform at the origin), so qpos0 is home:
    drive i  = distance of the carriage from the foot of its guide along the guide [m]
    arm i    = absolute angle of the arm (carriage -> tip) from +x towards +z [rad]
  All dimensions, masses and limits are this project's own choice: the paper gives none.
-->
<mujoco model="sliding_star">
  <compiler angle="radian" autolimits="true"/>

  <!-- Physics settings chosen for loop closure well below 1 um at dt = 0.5 ms: RK4 keeps the
       arms on their circles, a stiff (2 ms) critically damped loop pulls back what drifts (mjcf/README.md). -->
  <option timestep="0.0005" integrator="RK4" gravity="0 0 -9.81"
          solver="Newton" iterations="100" tolerance="1e-12">
    <!-- No geom collides (contype = conaffinity = 0): skip the collision pipeline. -->
    <flag contact="disable"/>
  </option>

  <default>
    <default class="sliding_star">
      <geom contype="0" conaffinity="0" group="2"/>
      <joint damping="0" armature="0" frictionloss="0"/>
      <equality solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
      <default class="rail">
        <geom type="capsule" size="0.012" rgba="0.55 0.57 0.6 1"/>
      </default>
      <default class="carriage">
        <geom type="box" size="0.04 0.03 0.025" rgba="0.2 0.35 0.7 1"/>
        <joint type="slide" limited="true"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.01" rgba="0.85 0.55 0.15 1"/>
        <joint type="hinge" axis="0 -1 0"/>
      </default>
      <default class="platform">
        <geom type="sphere" size="0.025" rgba="0.8 0.15 0.15 1"/>
        <joint type="slide"/>
      </default>
      <default class="drive">
        <motor gear="1" ctrlrange="-150 150"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Guides: static rails from q = 0.10 m to q = 0.70 m along each guide. -->
    <geom name="rail1" class="rail" fromto="-0.2 0 0.1  -0.2 0 0.7"/>
    <geom name="rail2" class="rail" fromto="0.013397460 0 -0.223205081  -0.506217783 0 -0.523205081"/>
    <geom name="rail3" class="rail" fromto="0.186602540 0 0.123205081  0.706217783 0 -0.176794919"/>

    <!-- Leg 1: guide at 90 deg, foot (-0.2, 0), home drive position q0 = sqrt(0.45^2 - 0.2^2). -->
    <body name="carriage1" childclass="carriage" pos="-0.2 0 0.403112887">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive1" axis="0 0 1" ref="0.403112887" range="0.153112887 0.653112887"/>
      <geom name="carriage1" class="carriage" euler="0 -1.570796327 0"/>
      <body name="arm1" childclass="arm" xyaxes="0.444444444 0 -0.895806416  0 1 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="0.00001 0.010125 0.010125"/>
        <joint name="arm1" ref="-1.110242335"/>
        <geom name="arm1" class="arm" fromto="0 0 0  0.45 0 0"/>
        <site name="arm1_tip" pos="0.45 0 0" size="0.006"/>
      </body>
    </body>

    <!-- Leg 2: guide at 210 deg. -->
    <body name="carriage2" childclass="carriage" pos="-0.249106001 0 -0.374761524">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive2" axis="-0.866025404 0 -0.5" ref="0.403112887" range="0.153112887 0.653112887"/>
      <geom name="carriage2" class="carriage" euler="0 -0.523598776 0"/>
      <body name="arm2" childclass="arm" xyaxes="0.553568891 0 0.832803388  0 1 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="0.00001 0.010125 0.010125"/>
        <joint name="arm2" ref="0.984152767"/>
        <geom name="arm2" class="arm" fromto="0 0 0  0.45 0 0"/>
        <site name="arm2_tip" pos="0.45 0 0" size="0.006"/>
      </body>
    </body>

    <!-- Leg 3: guide at 330 deg. -->
    <body name="carriage3" childclass="carriage" pos="0.449106001 0 -0.028351363">
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.001 0.001 0.001"/>
      <joint name="drive3" axis="0.866025404 0 -0.5" ref="0.403112887" range="0.153112887 0.653112887"/>
      <geom name="carriage3" class="carriage" euler="0 0.523598776 0"/>
      <body name="arm3" childclass="arm" xyaxes="-0.998013336 0 0.063003029  0 1 0">
        <inertial pos="0.225 0 0" mass="0.6" diaginertia="0.00001 0.010125 0.010125"/>
        <joint name="arm3" ref="3.078547870"/>
        <geom name="arm3" class="arm" fromto="0 0 0  0.45 0 0"/>
        <site name="arm3_tip" pos="0.45 0 0" size="0.006"/>
      </body>
    </body>

    <!-- Platform: a point mass on two slides; the loops close at its site. -->
    <body name="platform" childclass="platform" pos="0 0 0">
      <inertial pos="0 0 0" mass="0.8" diaginertia="0.001 0.001 0.001"/>
      <joint name="platform_x" axis="1 0 0"/>
      <joint name="platform_z" axis="0 0 1"/>
      <geom name="platform" class="platform"/>
      <site name="platform" pos="0 0 0" size="0.008"/>
    </body>
  </worldbody>

  <equality>
    <connect name="loop1" class="sliding_star" site1="arm1_tip" site2="platform"/>
    <connect name="loop2" class="sliding_star" site1="arm2_tip" site2="platform"/>
    <connect name="loop3" class="sliding_star" site1="arm3_tip" site2="platform"/>
  </equality>

  <actuator>
    <motor name="drive1" class="drive" joint="drive1"/>
    <motor name="drive2" class="drive" joint="drive2"/>
    <motor name="drive3" class="drive" joint="drive3"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0.403112887 -1.110242335 0.403112887 0.984152767 0.403112887 3.078547870 0 0"/>
  </keyframe>
</mujoco>
