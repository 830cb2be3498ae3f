<!-- The laser bench: table, tissue specimen, thermal camera, lights.  The Panda (from the
     example-robot-data URDF) with the fibre holder is attached at `robot_mount` by
     lasertwin.physics.robot.build_spec; see README.md.  Physics at 1 kHz, the Franka control rate. -->
<mujoco model="panda_laser">
  <include file="defaults.xml"/>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0.5 0 2.0" dir="0 0 -1" directional="true"/>
    <light name="side" pos="0.5 -1.0 1.2" dir="0 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" class="bench" type="plane" size="0 0 0.05" pos="0 0 -0.75" material="grid"/>
    <!-- table top at z = 0 (layout.TABLE_TOP_Z_M); the Panda stands on it -->
    <geom name="table" class="bench" size="0.6 0.45 0.02" pos="0.3 0 -0.02" rgba="0.55 0.45 0.35 1" group="2"/>
    <geom name="table_leg" class="bench_visual" size="0.05 0.05 0.365" pos="0.3 0 -0.385" rgba="0.3 0.3 0.3 1"/>
    <site name="robot_mount" pos="0 0 0" size="0.001" group="4"/>
  </worldbody>
  <include file="specimen.xml"/>
  <include file="thermal_camera.xml"/>
</mujoco>
