<!-- Floor, light, cameras and render settings shared by the Franka scenes. -->
<mujoco>
  <visual>
    <global offwidth="1280" offheight="720" azimuth="150" elevation="-25"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01"/>
  </visual>
  <asset>
    <texture name="sky_arm" type="skybox" builtin="gradient" rgb1="0.42 0.52 0.64" rgb2="0.08 0.09 0.11" width="512" height="3072"/>
    <texture name="floor" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.32 0.34 0.38" rgb2="0.27 0.29 0.33" mark="edge" markrgb="0.4 0.42 0.46"/>
    <material name="floor" texture="floor" texrepeat="6 6" reflectance="0"/>
    <material name="wood" rgba="0.62 0.47 0.33 1"/>
    <material name="obstacle" rgba="0.85 0.35 0.25 1"/>
    <material name="shelf" rgba="0.55 0.58 0.62 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0.5 -0.5 2.5" dir="-0.2 0.2 -1" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" contype="2" conaffinity="1"/>
    <camera name="front" pos="1.6 -1.2 1.25" xyaxes="0.693 0.721 0 -0.333 0.319 0.887"/>
    <camera name="side" pos="0.4 -1.9 0.7" xyaxes="1 0 0 0 0.13 0.991"/>
    <camera name="back" pos="-0.9 -0.7 1.3" xyaxes="0.447 -0.894 0 0.427 0.213 0.879"/>
    <camera name="top" pos="0.4 0 2.4" xyaxes="0 -1 0 1 0 0"/>
  </worldbody>
</mujoco>
