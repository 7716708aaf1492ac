<!-- A crate 0.2 m high in front of the quadruped, to climb or jump onto:
its top is at z = 0.2 m, from x = 0.8 to 1.6 m, y = -0.6 to 0.6 m. -->
<mujoco>
  <include file="common_quadruped.xml"/>
  <worldbody>
    <geom name="box" type="box" pos="1.2 0 0.1" size="0.4 0.6 0.1" material="crate" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
