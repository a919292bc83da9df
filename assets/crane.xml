<!--
  Gantry crane after the reference thesis (Table 3.1): a 200 t bridge on an x
  slide, a 40 t trolley on a y slide carried by the bridge, and a 16 t payload
  (point mass) on a rigid, massless 10 m rope hung from the trolley by a gimbal.
  Every value is derived in assets/README.md. Dynamics come only from the
  explicit <inertial> elements; all geoms are massless and collide with nothing.
-->
<mujoco model="gantry_crane">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>

  <default>
    <geom density="0" contype="0" conaffinity="0" group="1"/>
    <joint damping="0" frictionloss="0" armature="0"/>
    <default class="steel">
      <geom rgba="0.93 0.68 0.10 1"/>
    </default>
    <default class="rail">
      <geom type="box" size="30 0.15 0.15" rgba="0.35 0.35 0.38 1"/>
    </default>
    <default class="leg">
      <geom type="box" size="0.6 0.6 12.25" rgba="0.93 0.68 0.10 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Runway rails along x, 30 m apart (the bridge's span). -->
    <geom name="rail_left" class="rail" pos="20 -15 0.15"/>
    <geom name="rail_right" class="rail" pos="20 15 0.15"/>

    <body name="bridge" pos="0 0 0">
      <joint name="bridge_x" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 24" mass="200000" diaginertia="1 1 1"/>
      <geom name="leg_left_front" class="leg" pos="2.5 -15 12.55"/>
      <geom name="leg_left_back" class="leg" pos="-2.5 -15 12.55"/>
      <geom name="leg_right_front" class="leg" pos="2.5 15 12.55"/>
      <geom name="leg_right_back" class="leg" pos="-2.5 15 12.55"/>
      <geom name="sill_left" class="steel" type="box" size="3.4 0.7 0.5" pos="0 -15 0.8"/>
      <geom name="sill_right" class="steel" type="box" size="3.4 0.7 0.5" pos="0 15 0.8"/>
      <geom name="girder_front" class="steel" type="box" size="0.5 16 0.9" pos="1.6 0 23.5"/>
      <geom name="girder_back" class="steel" type="box" size="0.5 16 0.9" pos="-1.6 0 23.5"/>

      <body name="trolley" pos="0 0 24.5">
        <joint name="trolley_y" type="slide" axis="0 1 0"/>
        <inertial pos="0 0 0.8" mass="40000" diaginertia="1 1 1"/>
        <geom name="trolley_frame" type="box" size="2.3 1.8 0.7" pos="0 0 1.1" rgba="0.20 0.32 0.55 1"/>
        <geom name="hoist_drum" type="cylinder" size="0.6 1.2" pos="0 0 1.1" euler="1.5708 0 0" rgba="0.25 0.25 0.25 1"/>
        <site name="pivot" pos="0 0 0" size="0.2" rgba="1 0 0 1"/>

        <!-- Gimbal: the outer hinge about x gives theta_y, the inner hinge about
             -y gives theta_x, so that the payload sits exactly at thesis eq. 3.1:
             x_p = x + l sin(theta_x), y_p = y + l cos(theta_x) sin(theta_y),
             z_p = -l cos(theta_x) cos(theta_y) (relative to the pivot). -->
        <body name="payload" pos="0 0 0">
          <joint name="sway_y" type="hinge" axis="1 0 0"/>
          <joint name="sway_x" type="hinge" axis="0 -1 0"/>
          <!-- Point mass at the rope's end: the tiny inertia keeps the
               pendulum the thesis's point-mass pendulum. -->
          <inertial pos="0 0 -10" mass="16000" diaginertia="1e-6 1e-6 1e-6"/>
          <geom name="rope" type="capsule" fromto="0 0 0 0 0 -8.7" size="0.04" rgba="0.1 0.1 0.1 1"/>
          <geom name="spreader" type="box" size="3.0 1.2 0.1" pos="0 0 -8.6" rgba="0.2 0.2 0.2 1"/>
          <geom name="container" type="box" size="3.03 1.22 1.295" pos="0 0 -10" rgba="0.70 0.15 0.12 1"/>
          <site name="payload" pos="0 0 -10" size="0.2" rgba="0 1 0 1"/>
          <camera name="follow" mode="trackcom" pos="-22 -22 -6" xyaxes="0.707 -0.707 0.000 0.090 0.090 0.992"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="drive_x" joint="bridge_x" gear="1"/>
    <motor name="drive_y" joint="trolley_y" gear="1"/>
  </actuator>

  <!-- Sensors are the trajectory's columns: the closed loop records
       sensordata after each step, which MuJoCo computes at the step's start
       (its first RK4 stage), so a row is the state, the payload site and the
       force MuJoCo applied, all at one sample time. -->
  <sensor>
    <jointpos name="x" joint="bridge_x"/>
    <jointvel name="x_dot" joint="bridge_x"/>
    <jointpos name="theta_x" joint="sway_x"/>
    <jointvel name="theta_x_dot" joint="sway_x"/>
    <jointpos name="y" joint="trolley_y"/>
    <jointvel name="y_dot" joint="trolley_y"/>
    <jointpos name="theta_y" joint="sway_y"/>
    <jointvel name="theta_y_dot" joint="sway_y"/>
    <framepos name="payload" objtype="site" objname="payload"/>
    <actuatorfrc name="u_x" actuator="drive_x"/>
    <actuatorfrc name="u_y" actuator="drive_y"/>
  </sensor>
</mujoco>
