<mujoco model="keypad">
  <!-- A 3x4 keypad: keys of 1.5 cm radius, 7 cm apart, on a plate facing the user (its -x side). -->
  <worldbody>
    <body name="keypad">
      <geom name="plate" type="box" size="0.01 0.13 0.16" rgba="0.85 0.85 0.88 1"/>
      <site name="target_1" pos="-0.012 0.070 0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_2" pos="-0.012 0.000 0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_3" pos="-0.012 -0.070 0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_4" pos="-0.012 0.070 0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_5" pos="-0.012 0.000 0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_6" pos="-0.012 -0.070 0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_7" pos="-0.012 0.070 -0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_8" pos="-0.012 0.000 -0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_9" pos="-0.012 -0.070 -0.035" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_10" pos="-0.012 0.070 -0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_11" pos="-0.012 0.000 -0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
      <site name="target_12" pos="-0.012 -0.070 -0.105" size="0.015" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
