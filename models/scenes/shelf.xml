<!-- A shelf in front of the Franka: three boards between two side walls and a back wall. -->
<mujoco>
  <include file="common_arm.xml"/>
  <worldbody>
    <geom name="shelf_back" type="box" pos="0.86 0 0.6" size="0.01 0.42 0.6" material="shelf" contype="2" conaffinity="1"/>
    <geom name="shelf_left" type="box" pos="0.68 0.41 0.6" size="0.18 0.01 0.6" material="shelf" contype="2" conaffinity="1"/>
    <geom name="shelf_right" type="box" pos="0.68 -0.41 0.6" size="0.18 0.01 0.6" material="shelf" contype="2" conaffinity="1"/>
    <geom name="shelf_board_0" type="box" pos="0.68 0 0.3" size="0.18 0.4 0.01" material="shelf" contype="2" conaffinity="1"/>
    <geom name="shelf_board_1" type="box" pos="0.68 0 0.65" size="0.18 0.4 0.01" material="shelf" contype="2" conaffinity="1"/>
    <geom name="shelf_board_2" type="box" pos="0.68 0 1.0" size="0.18 0.4 0.01" material="shelf" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
