<!-- The quadruped on flat ground. -->
<mujoco>
  <include file="common_quadruped.xml"/>
</mujoco>
