<!-- Thermal camera (FLIR A655sc with its standard 25 deg lens: 25 x 18.8 deg field of view,
     640 x 480 pixels).  build_spec sets the mount's pose from lasertwin.physics.layout.camera_pose()
     (MuJoCo camera convention: looks along its -z, y up in the image).  The housing (about
     216 x 73 x 75 mm) lies behind the optical centre, along +z; build_spec adds a vertical
     post from the table to the housing. -->
<mujoco>
  <worldbody>
    <body name="thermal_camera_mount" pos="0.5 -0.225 0.288">
      <camera name="thermal_camera" fovy="18.8" resolution="640 480"/>
      <geom name="camera_housing" class="bench" size="0.0365 0.0375 0.085" pos="0 0 0.108"
            rgba="0.25 0.25 0.28 1" group="2"/>
      <geom name="camera_lens" class="bench" type="cylinder" size="0.025 0.0115" pos="0 0 0.0115"
            rgba="0.1 0.1 0.1 1" group="2"/>
    </body>
  </worldbody>
</mujoco>
