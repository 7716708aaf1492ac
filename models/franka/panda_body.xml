<!-- Franka Emika Panda: kinematic tree, inertias and collision capsules.

Kinematics: the published modified Denavit-Hartenberg parameters
(d1=0.333, d3=0.316, a4=0.0825, a5=-0.0825, d5=0.384, a7=0.088, flange 0.107 m,
hand rotated -45 deg about the flange z axis). A DH row (a, d, alpha) becomes a
body with pos = (a, -d sin(alpha), d cos(alpha)) and quat = Rx(alpha); the joint
turns about the body z axis.

Inertias: the identified parameters of Gaz et al. (2019), as published in
franka_description/robots/common/inertial.yaml.

Collision: the capsules of the real robot's self-collision model
(franka_description), one or two per link; they are also what is drawn.
Collision groups: robot geoms contype=1 conaffinity=1, environment geoms
contype=2 conaffinity=1, so the robot collides with itself and the world while
static world geoms never collide with each other.

This file is included by panda.xml (position actuators) and panda_torque.xml
(torque actuators); load those, not this one.
-->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="panda">
      <joint armature="0.1" damping="1" frictionloss="0"/>
      <geom type="capsule" contype="1" conaffinity="1" group="0" material="panda_white"/>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.01" damping="10"/>
        <geom type="box" material="panda_dark" friction="1 0.005 0.0001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="panda_white" rgba="0.93 0.93 0.93 1" specular="0.3" shininess="0.5"/>
    <material name="panda_dark" rgba="0.25 0.25 0.27 1" specular="0.2"/>
  </asset>

  <worldbody>
    <body name="link0" childclass="panda">
      <inertial pos="-0.041018 -0.00014 0.049974" mass="0.629769"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-07 0.00015 8.2299e-06"/>
      <geom name="link0_c0" fromto="-0.09 0 0.065 -0.06 0 0.065" size="0.06" material="panda_dark"/>
      <body name="link1" pos="0 0 0.333">
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
        <joint name="joint1" range="-2.8973 2.8973" actuatorfrcrange="-87 87"/>
        <geom name="link1_c0" fromto="0 0 -0.268 0 0 -0.05" size="0.06"/>
        <body name="link2" quat="0.70710678 -0.70710678 0 0">
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
          <joint name="joint2" range="-1.7628 1.7628" actuatorfrcrange="-87 87"/>
          <geom name="link2_c0" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0">
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
            <joint name="joint3" range="-2.8973 2.8973" actuatorfrcrange="-87 87"/>
            <geom name="link3_c0" fromto="0 0 -0.22 0 0 -0.07" size="0.06"/>
            <body name="link4" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0">
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
              <joint name="joint4" range="-3.0718 -0.0698" actuatorfrcrange="-87 87"/>
              <geom name="link4_c0" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0">
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
                <joint name="joint5" range="-2.8973 2.8973" actuatorfrcrange="-12 12"/>
                <geom name="link5_c0" fromto="0 0 -0.31 0 0 -0.21" size="0.06"/>
                <geom name="link5_c1" fromto="0 0.08 -0.2 0 0.08 -0.06" size="0.025"/>
                <body name="link6" quat="0.70710678 0.70710678 0 0">
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                  <joint name="joint6" range="-0.0175 3.7525" actuatorfrcrange="-12 12"/>
                  <geom name="link6_c0" fromto="0 0 -0.07 0 0 0.01" size="0.05" material="panda_dark"/>
                  <body name="link7" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0">
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                    <joint name="joint7" range="-2.8973 2.8973" actuatorfrcrange="-12 12"/>
                    <geom name="link7_c0" fromto="0 0 -0.06 0 0 0.08" size="0.04"/>
                    <geom name="link7_c1" fromto="0.0389 0.0389 0.082 0.0460 0.0460 0.082" size="0.03"/>
                    <site name="flange" pos="0 0 0.107" size="0.005" group="4"/>
                    <body name="hand" pos="0 0 0.107" quat="0.92387953 0 0 -0.38268343">
                      <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                      <geom name="hand_c0" fromto="0 -0.05 0.04 0 0.05 0.04" size="0.04"/>
                      <geom name="hand_c1" fromto="0 -0.05 0.1 0 0.05 0.1" size="0.02" material="panda_dark"/>
                      <site name="ee" pos="0 0 0.1034" size="0.01" rgba="1 0.2 0.2 1" group="4"/>
                      <body name="left_finger" pos="0 0 0.0584">
                        <inertial pos="0 0 0" mass="0.015" diaginertia="2.375e-06 2.375e-06 7.5e-07"/>
                        <joint name="finger_joint1" class="finger"/>
                        <geom name="left_finger_c0" class="finger" pos="0 0.0076 0.045" size="0.00875 0.0076 0.00925"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584">
                        <inertial pos="0 0 0" mass="0.015" diaginertia="2.375e-06 2.375e-06 7.5e-07"/>
                        <joint name="finger_joint2" class="finger" axis="0 -1 0"/>
                        <geom name="right_finger_c0" class="finger" pos="0 -0.0076 0.045" size="0.00875 0.0076 0.00925"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- link0 is welded to the world, so MuJoCo does not filter it as link1's parent. -->
    <exclude body1="link0" body2="link1"/>
    <!-- Joint 2 limits keep the upper arm off the base column; the coarse capsules overlap near them. -->
    <exclude body1="link1" body2="link3"/>
    <exclude body1="left_finger" body2="right_finger"/>
    <exclude body1="link7" body2="left_finger"/>
    <exclude body1="link7" body2="right_finger"/>
  </contact>

  <equality>
    <joint joint1="finger_joint1" joint2="finger_joint2" polycoef="0 1 0 0 0" solimp="0.95 0.99 0.001" solref="0.005 1"/>
  </equality>
</mujoco>
