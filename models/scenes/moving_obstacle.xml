<!-- The table scene with a ball on a mocap body (moved by writing data.mocap_pos). -->
<mujoco>
  <include file="table.xml"/>
  <worldbody>
    <body name="moving_obstacle" mocap="true" pos="0.5 0.35 0.55">
      <geom name="moving_obstacle" type="sphere" size="0.06" material="obstacle" contype="2" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
