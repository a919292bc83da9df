<mujoco model="gantry_crane_scene">
  <include file="crane.xml"/>

  <statistic center="10 0 12" extent="40"/>

  <visual>
    <!-- 1280x720 offscreen frames for videos; shadows are switched off at
         render time on software GL, so a small shadow map is enough. -->
    <global offwidth="1280" offheight="720" azimuth="-120" elevation="-20"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="200"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.3" width="512" height="512"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.42 0.44 0.40" rgb2="0.36 0.38 0.34" width="300" height="300"/>
    <material name="ground" texture="ground" texrepeat="20 20" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="10 -20 60" dir="0 0.3 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="80 60 0.1" pos="15 0 0" material="ground"/>
    <camera name="overview" pos="-32 -40 30" xyaxes="0.707 -0.707 0.000 0.214 0.214 0.953" fovy="45"/>
  </worldbody>
</mujoco>
