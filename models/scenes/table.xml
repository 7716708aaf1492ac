<!-- A table in front of the Franka; its top surface is at z = 0.25 m, from x = 0.3 to 0.9 m. -->
<mujoco>
  <include file="common_arm.xml"/>
  <worldbody>
    <geom name="table" type="box" pos="0.6 0 0.23" size="0.3 0.6 0.02" material="wood" contype="2" conaffinity="1"/>
    <geom name="table_leg_0" type="box" pos="0.33 0.57 0.105" size="0.02 0.02 0.105" material="wood" contype="2" conaffinity="1"/>
    <geom name="table_leg_1" type="box" pos="0.33 -0.57 0.105" size="0.02 0.02 0.105" material="wood" contype="2" conaffinity="1"/>
    <geom name="table_leg_2" type="box" pos="0.87 0.57 0.105" size="0.02 0.02 0.105" material="wood" contype="2" conaffinity="1"/>
    <geom name="table_leg_3" type="box" pos="0.87 -0.57 0.105" size="0.02 0.02 0.105" material="wood" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
