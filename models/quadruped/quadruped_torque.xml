<!-- The ANYmal-like quadruped with joint torque actuators: ctrl = joint torque in N m,
limited to 80 N m. Actuators are named after their joints, in the order LF, RF,
LH, RH and HAA, HFE, KFE within a leg.

Keyframe "stand": the nominal stand pose (HAA 0, HFE +-0.4, KFE -+0.8 rad) with the
feet on flat ground and ctrl = 0; labkit.Quadruped.stand_controller() holds it. -->
<mujoco model="quadruped_torque">
  <include file="quadruped_body.xml"/>
  <actuator>
    <motor name="LF_HAA" joint="LF_HAA" ctrlrange="-80 80"/>
    <motor name="LF_HFE" joint="LF_HFE" ctrlrange="-80 80"/>
    <motor name="LF_KFE" joint="LF_KFE" ctrlrange="-80 80"/>
    <motor name="RF_HAA" joint="RF_HAA" ctrlrange="-80 80"/>
    <motor name="RF_HFE" joint="RF_HFE" ctrlrange="-80 80"/>
    <motor name="RF_KFE" joint="RF_KFE" ctrlrange="-80 80"/>
    <motor name="LH_HAA" joint="LH_HAA" ctrlrange="-80 80"/>
    <motor name="LH_HFE" joint="LH_HFE" ctrlrange="-80 80"/>
    <motor name="LH_KFE" joint="LH_KFE" ctrlrange="-80 80"/>
    <motor name="RH_HAA" joint="RH_HAA" ctrlrange="-80 80"/>
    <motor name="RH_HFE" joint="RH_HFE" ctrlrange="-80 80"/>
    <motor name="RH_KFE" joint="RH_KFE" ctrlrange="-80 80"/>
  </actuator>
  <keyframe>
    <key name="stand"
         qpos="0 0 0.59548 1 0 0 0
               0 0.4 -0.8  0 0.4 -0.8  0 -0.4 0.8  0 -0.4 0.8"
         ctrl="0 0 0  0 0 0  0 0 0  0 0 0"/>
  </keyframe>
</mujoco>
