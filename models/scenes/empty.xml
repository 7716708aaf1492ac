<!-- The Franka on an empty floor. -->
<mujoco>
  <include file="common_arm.xml"/>
</mujoco>
