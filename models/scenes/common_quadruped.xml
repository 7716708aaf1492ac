<!-- Floor, sky, light, cameras and render settings shared by the quadruped scenes.
The camera "track" that follows the robot is in the robot file (it belongs to the base). -->
<mujoco>
  <visual>
    <global offwidth="1280" offheight="720" azimuth="120" elevation="-20"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01"/>
  </visual>
  <asset>
    <texture name="ground" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.32 0.34 0.38" rgb2="0.27 0.29 0.33" mark="edge" markrgb="0.4 0.42 0.46"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.55 0.65" rgb2="0.1 0.12 0.15"
             width="256" height="1536"/>
    <material name="ground" texture="ground" texrepeat="20 20" reflectance="0"/>
    <material name="terrain" rgba="0.55 0.58 0.62 1"/>
    <material name="crate" rgba="0.62 0.47 0.33 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="1 -1 4" dir="-0.2 0.2 -1" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <geom name="floor" type="plane" size="10 10 0.05" material="ground" contype="2" conaffinity="1"/>
    <!-- fixed views of the start area and the terrain in front of the robot (+x) -->
    <camera name="side" pos="1.2 -3.4 1.1" xyaxes="1 0 0 0 0.229 0.973"/>
    <camera name="behind" pos="-1.6 -1.8 1.3" xyaxes="0.584 -0.812 0 0.262 0.189 0.947"/>
    <camera name="top" pos="1.4 0 6" xyaxes="0 -1 0 1 0 0"/>
  </worldbody>
</mujoco>
