<!-- The tissue specimen: a block on the table whose top face is the heat solver's tissue plane.
     lasertwin.physics.robot.build_spec sets its pose and size from lasertwin/physics/layout.py
     (SPECIMEN_CENTRE_M, SPECIMEN_SIZE_M); the values below are those defaults. -->
<mujoco>
  <worldbody>
    <body name="specimen" pos="0.5 0 0.01">
      <geom name="specimen" class="bench" size="0.04 0.04 0.01" rgba="0.85 0.45 0.4 1" group="2"/>
      <!-- Frame of the tissue plane: origin at the top-face centre, z the outward normal. -->
      <site name="tissue_plane" pos="0 0 0.01" size="0.002" rgba="0 0 1 0.5" group="4"/>
    </body>
  </worldbody>
</mujoco>
