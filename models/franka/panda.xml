<!-- Franka Panda with joint-position actuators (the default variant).
Gains follow the stiffness of the real robot's joint impedance controller;
force ranges are the published torque limits (87 N m joints 1-4, 12 N m joints 5-7). -->
<mujoco model="panda">
  <include file="panda_body.xml"/>
  <actuator>
    <position name="joint1" joint="joint1" kp="4500" kv="450" ctrlrange="-2.8973 2.8973" forcerange="-87 87"/>
    <position name="joint2" joint="joint2" kp="4500" kv="450" ctrlrange="-1.7628 1.7628" forcerange="-87 87"/>
    <position name="joint3" joint="joint3" kp="3500" kv="350" ctrlrange="-2.8973 2.8973" forcerange="-87 87"/>
    <position name="joint4" joint="joint4" kp="3500" kv="350" ctrlrange="-3.0718 -0.0698" forcerange="-87 87"/>
    <position name="joint5" joint="joint5" kp="2000" kv="200" ctrlrange="-2.8973 2.8973" forcerange="-12 12"/>
    <position name="joint6" joint="joint6" kp="2000" kv="200" ctrlrange="-0.0175 3.7525" forcerange="-12 12"/>
    <position name="joint7" joint="joint7" kp="2000" kv="200" ctrlrange="-2.8973 2.8973" forcerange="-12 12"/>
    <position name="fingers" joint="finger_joint1" kp="100" kv="10" ctrlrange="0 0.04" forcerange="-70 70"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0.04 0.04"
         ctrl="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0.04"/>
  </keyframe>
</mujoco>
