<!-- A wall at x = 0.45 m with a 0.3 m square window centred at y = 0, z = 0.5 m:
the arm has to reach through the window. -->
<mujoco>
  <include file="common_arm.xml"/>
  <worldbody>
    <geom name="wall_bottom" type="box" pos="0.45 0 0.175" size="0.02 0.6 0.175" material="shelf" contype="2" conaffinity="1"/>
    <geom name="wall_top" type="box" pos="0.45 0 0.975" size="0.02 0.6 0.325" material="shelf" contype="2" conaffinity="1"/>
    <geom name="wall_left" type="box" pos="0.45 0.375 0.5" size="0.02 0.225 0.15" material="shelf" contype="2" conaffinity="1"/>
    <geom name="wall_right" type="box" pos="0.45 -0.375 0.5" size="0.02 0.225 0.15" material="shelf" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
