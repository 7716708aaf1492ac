<!-- Stepped terrain in front of the quadruped: steps of 6 cm up to a platform and
down again. Step tops: z = 0.06 (x 0.8-1.15 m), 0.12 (x 1.15-1.5 m), platform
0.18 (x 1.5-2.3 m), 0.12 (x 2.3-2.65 m), 0.06 (x 2.65-3.0 m); all span
y = -0.8 to 0.8 m. -->
<mujoco>
  <include file="common_quadruped.xml"/>
  <worldbody>
    <geom name="step_up_1" type="box" pos="0.975 0 0.03" size="0.175 0.8 0.03" material="terrain" contype="2" conaffinity="1"/>
    <geom name="step_up_2" type="box" pos="1.325 0 0.06" size="0.175 0.8 0.06" material="terrain" contype="2" conaffinity="1"/>
    <geom name="platform" type="box" pos="1.9 0 0.09" size="0.4 0.8 0.09" material="terrain" contype="2" conaffinity="1"/>
    <geom name="step_down_2" type="box" pos="2.475 0 0.06" size="0.175 0.8 0.06" material="terrain" contype="2" conaffinity="1"/>
    <geom name="step_down_1" type="box" pos="2.825 0 0.03" size="0.175 0.8 0.03" material="terrain" contype="2" conaffinity="1"/>
  </worldbody>
</mujoco>
