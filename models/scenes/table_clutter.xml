<!-- The table scene with boxes and spheres on it: a pillar, two boxes and two balls. -->
<mujoco>
  <include file="table.xml"/>
  <worldbody>
    <geom name="pillar" type="box" pos="0.5 0 0.45" size="0.04 0.04 0.2" material="obstacle" contype="2" conaffinity="1"/>
    <geom name="box_0" type="box" pos="0.65 0.3 0.32" size="0.06 0.08 0.07" material="obstacle" contype="2" conaffinity="1"/>
    <geom name="box_1" type="box" pos="0.72 -0.28 0.3" size="0.08 0.05 0.05" quat="0.92388 0 0 0.38268" material="obstacle" contype="2" conaffinity="1"/>
    <geom name="ball_0" type="sphere" pos="0.45 -0.3 0.33" size="0.08" material="obstacle" contype="2" conaffinity="1"/>
    <geom name="ball_1" type="sphere" pos="0.78 0.05 0.31" size="0.06" material="obstacle" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
