<!-- Franka Panda with joint-torque actuators (ctrl = joint torque in N m, limited to
the published torque limits). The gripper keeps its position actuator. -->
<mujoco model="panda_torque">
  <include file="panda_body.xml"/>
  <actuator>
    <motor name="joint1" joint="joint1" ctrlrange="-87 87"/>
    <motor name="joint2" joint="joint2" ctrlrange="-87 87"/>
    <motor name="joint3" joint="joint3" ctrlrange="-87 87"/>
    <motor name="joint4" joint="joint4" ctrlrange="-87 87"/>
    <motor name="joint5" joint="joint5" ctrlrange="-12 12"/>
    <motor name="joint6" joint="joint6" ctrlrange="-12 12"/>
    <motor name="joint7" joint="joint7" ctrlrange="-12 12"/>
    <position name="fingers" joint="finger_joint1" kp="100" kv="10" ctrlrange="0 0.04" forcerange="-70 70"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0.04 0.04"
         ctrl="0 0 0 0 0 0 0 0.04"/>
  </keyframe>
</mujoco>
