<!-- An ANYmal-like quadruped: kinematic tree, inertias and collision primitives.

Written for this lab (not ANYbotics' model); sizes and masses are close to ANYmal C.
All body frames are aligned with the base in the zero configuration (x forward,
y left, z up), so every joint axis is a base axis:

  base   box 0.70 x 0.24 x 0.18 m, 24.8 kg, free joint
  <LEG>_hip     at (+-0.30, +-0.10, 0) from the base centre   HAA about x, 2.5 kg
  <LEG>_thigh   at (+-0.06, +-0.08, 0) from the HAA axis      HFE about y, 3.0 kg
  <LEG>_shank   at (0, 0, -0.285) from the HFE axis (thigh)   KFE about y, 0.8 kg
  foot          sphere r = 0.03 centred at (0, 0, -0.33) from the KFE axis (shank)

Legs LF, RF, LH, RH (left/right, front/hind); total mass 50.0 kg. Signs: a
positive HFE or KFE angle swings the lower leg backwards (right-hand rule about
+y); a positive HAA angle swings the leg to the left (about +x). The joint
limits keep ANYmal's "X" layout: front knees point backwards (KFE <= 0), hind
knees forwards (KFE >= 0). The stand pose is HAA 0, HFE +-0.4, KFE -+0.8 rad.

Drives: torque limit 80 N m on every joint (actuatorfrcrange), armature
0.02 kg m^2 (reflected rotor inertia), viscous damping 0.5 N m s/rad.

Contacts: sphere feet with friction 1. Elliptic friction cones with impratio 100
stop the slow outward creep of loaded feet that MuJoCo's default soft pyramidal
cones show (the base sank 14 mm in 10 s at the stand pose with pyramidal cones,
0.08 mm with these); mj_step is no slower (about 24 us here). Timestep 2 ms, implicitfast integrator.

Collision groups: robot geoms contype=1 conaffinity=1, environment geoms
contype=2 conaffinity=1, so the robot collides with itself and the world while
static world geoms never collide with each other.

This file is included by quadruped.xml (position actuators) and
quadruped_torque.xml (torque actuators); load those, not this one.
-->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100"/>

  <default>
    <default class="quadruped">
      <joint type="hinge" armature="0.02" damping="0.5" actuatorfrcrange="-80 80"/>
      <geom contype="1" conaffinity="1" group="0" material="quadruped_leg"/>
      <default class="HAA">
        <joint axis="1 0 0" range="-0.7 0.7"/>
      </default>
      <default class="HFE">
        <joint axis="0 1 0" range="-1.6 1.6"/>
      </default>
      <default class="KFE_front">
        <joint axis="0 1 0" range="-2.6 0"/>
      </default>
      <default class="KFE_hind">
        <joint axis="0 1 0" range="0 2.6"/>
      </default>
      <default class="hip">
        <geom type="capsule" size="0.05" material="quadruped_dark"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.04" fromto="0 0 0 0 0 -0.285"/>
      </default>
      <default class="shank">
        <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.30"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.03" pos="0 0 -0.33" friction="1.0 0.005 0.0001" condim="3"
              material="quadruped_dark"/>
        <site type="sphere" size="0.01" pos="0 0 -0.33" group="4" rgba="1 0.2 0.2 1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="quadruped_body" rgba="0.85 0.45 0.12 1" specular="0.3" shininess="0.4"/>
    <material name="quadruped_leg" rgba="0.88 0.88 0.88 1" specular="0.3" shininess="0.4"/>
    <material name="quadruped_dark" rgba="0.2 0.2 0.22 1" specular="0.2"/>
  </asset>

  <worldbody>
    <body name="base" pos="0 0 0.6" childclass="quadruped">
      <freejoint name="base"/>
      <inertial pos="0 0 0" mass="24.8" diaginertia="0.27 0.80 0.78"/>
      <geom name="base" type="box" size="0.35 0.12 0.09" material="quadruped_body"/>
      <!-- follows the robot's centre of mass at a fixed offset, world-aligned -->
      <camera name="track" mode="trackcom" pos="1.0 -2.2 0.4" xyaxes="0.926 0.379 0 -0.093 0.227 0.970"/>

      <body name="LF_hip" pos="0.30 0.10 0">
        <inertial pos="0.04 0.05 0" mass="2.5" diaginertia="0.005 0.005 0.004"/>
        <joint name="LF_HAA" class="HAA"/>
        <geom name="LF_hip" class="hip" fromto="0 0 0 0.06 0.08 0"/>
        <body name="LF_thigh" pos="0.06 0.08 0">
          <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.03 0.03 0.004"/>
          <joint name="LF_HFE" class="HFE"/>
          <geom name="LF_thigh" class="thigh"/>
          <body name="LF_shank" pos="0 0 -0.285">
            <inertial pos="0 0 -0.12" mass="0.8" diaginertia="0.01 0.01 0.001"/>
            <joint name="LF_KFE" class="KFE_front"/>
            <geom name="LF_shank" class="shank"/>
            <geom name="LF_foot" class="foot"/>
            <site name="LF_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="RF_hip" pos="0.30 -0.10 0">
        <inertial pos="0.04 -0.05 0" mass="2.5" diaginertia="0.005 0.005 0.004"/>
        <joint name="RF_HAA" class="HAA"/>
        <geom name="RF_hip" class="hip" fromto="0 0 0 0.06 -0.08 0"/>
        <body name="RF_thigh" pos="0.06 -0.08 0">
          <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.03 0.03 0.004"/>
          <joint name="RF_HFE" class="HFE"/>
          <geom name="RF_thigh" class="thigh"/>
          <body name="RF_shank" pos="0 0 -0.285">
            <inertial pos="0 0 -0.12" mass="0.8" diaginertia="0.01 0.01 0.001"/>
            <joint name="RF_KFE" class="KFE_front"/>
            <geom name="RF_shank" class="shank"/>
            <geom name="RF_foot" class="foot"/>
            <site name="RF_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="LH_hip" pos="-0.30 0.10 0">
        <inertial pos="-0.04 0.05 0" mass="2.5" diaginertia="0.005 0.005 0.004"/>
        <joint name="LH_HAA" class="HAA"/>
        <geom name="LH_hip" class="hip" fromto="0 0 0 -0.06 0.08 0"/>
        <body name="LH_thigh" pos="-0.06 0.08 0">
          <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.03 0.03 0.004"/>
          <joint name="LH_HFE" class="HFE"/>
          <geom name="LH_thigh" class="thigh"/>
          <body name="LH_shank" pos="0 0 -0.285">
            <inertial pos="0 0 -0.12" mass="0.8" diaginertia="0.01 0.01 0.001"/>
            <joint name="LH_KFE" class="KFE_hind"/>
            <geom name="LH_shank" class="shank"/>
            <geom name="LH_foot" class="foot"/>
            <site name="LH_foot" class="foot"/>
          </body>
        </body>
      </body>

      <body name="RH_hip" pos="-0.30 -0.10 0">
        <inertial pos="-0.04 -0.05 0" mass="2.5" diaginertia="0.005 0.005 0.004"/>
        <joint name="RH_HAA" class="HAA"/>
        <geom name="RH_hip" class="hip" fromto="0 0 0 -0.06 -0.08 0"/>
        <body name="RH_thigh" pos="-0.06 -0.08 0">
          <inertial pos="0 0 -0.2" mass="3.0" diaginertia="0.03 0.03 0.004"/>
          <joint name="RH_HFE" class="HFE"/>
          <geom name="RH_thigh" class="thigh"/>
          <body name="RH_shank" pos="0 0 -0.285">
            <inertial pos="0 0 -0.12" mass="0.8" diaginertia="0.01 0.01 0.001"/>
            <joint name="RH_KFE" class="KFE_hind"/>
            <geom name="RH_shank" class="shank"/>
            <geom name="RH_foot" class="foot"/>
            <site name="RH_foot" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
