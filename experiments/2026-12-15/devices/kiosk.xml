<mujoco model="kiosk">
  <!-- A wall kiosk screen with six touch targets of 2.5 cm radius. -->
  <worldbody>
    <body name="kiosk">
      <geom name="screen" type="box" size="0.01 0.2 0.13" rgba="0.1 0.1 0.12 1"/>
      <site name="target_1" pos="-0.012 0.12 0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
      <site name="target_2" pos="-0.012 0.00 0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
      <site name="target_3" pos="-0.012 -0.12 0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
      <site name="target_4" pos="-0.012 0.12 -0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
      <site name="target_5" pos="-0.012 0.00 -0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
      <site name="target_6" pos="-0.012 -0.12 -0.06" size="0.025" rgba="0.9 0.5 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
