<!-- The ANYmal-like quadruped with joint position servos (the default variant):
ctrl = target joint angles in rad, actuator torque = kp (ctrl - q) - kv qdot with
kp = 150 N m/rad, kv = 4 N m s/rad, limited to 80 N m. Actuators are named after
their joints, in the order LF, RF, LH, RH and HAA, HFE, KFE within a leg.

Keyframe "stand": ctrl is the nominal stand pose (HAA 0, HFE +-0.4, KFE -+0.8 rad);
qpos is where the robot then rests on flat ground: the servos yield about 0.07 rad
at the knees under the 50 kg load, so the base sits at z = 0.586 m instead of the
0.596 m of the nominal pose. -->
<mujoco model="quadruped">
  <include file="quadruped_body.xml"/>
  <default>
    <default class="pd">
      <position kp="150" kv="4" forcerange="-80 80"/>
    </default>
  </default>
  <actuator>
    <position name="LF_HAA" joint="LF_HAA" class="pd" ctrlrange="-0.7 0.7"/>
    <position name="LF_HFE" joint="LF_HFE" class="pd" ctrlrange="-1.6 1.6"/>
    <position name="LF_KFE" joint="LF_KFE" class="pd" ctrlrange="-2.6 0"/>
    <position name="RF_HAA" joint="RF_HAA" class="pd" ctrlrange="-0.7 0.7"/>
    <position name="RF_HFE" joint="RF_HFE" class="pd" ctrlrange="-1.6 1.6"/>
    <position name="RF_KFE" joint="RF_KFE" class="pd" ctrlrange="-2.6 0"/>
    <position name="LH_HAA" joint="LH_HAA" class="pd" ctrlrange="-0.7 0.7"/>
    <position name="LH_HFE" joint="LH_HFE" class="pd" ctrlrange="-1.6 1.6"/>
    <position name="LH_KFE" joint="LH_KFE" class="pd" ctrlrange="0 2.6"/>
    <position name="RH_HAA" joint="RH_HAA" class="pd" ctrlrange="-0.7 0.7"/>
    <position name="RH_HFE" joint="RH_HFE" class="pd" ctrlrange="-1.6 1.6"/>
    <position name="RH_KFE" joint="RH_KFE" class="pd" ctrlrange="0 2.6"/>
  </actuator>
  <keyframe>
    <key name="stand"
         qpos="0 0 0.58633 1 0 0 0
               0.00253 0.43513 -0.87159  -0.00253 0.43513 -0.87159
               0.00253 -0.43513 0.87159  -0.00253 -0.43513 0.87159"
         ctrl="0 0.4 -0.8  0 0.4 -0.8  0 -0.4 0.8  0 -0.4 0.8"/>
  </keyframe>
</mujoco>
