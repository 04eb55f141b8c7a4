<mujoco model="showroom">
  <!-- Hybrid configuration with a wider camera set for presentations (see docs/running.md). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <worldbody>
    <camera name="rear_quarter" pos="-2.2 -1.4 1.3" xyaxes="0.54 -0.84 0 0.3 0.19 0.93" fovy="45"/>
    <camera name="top" pos="0 0.5 3.2" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="low" pos="1.8 1.8 0.0" xyaxes="-0.7 0.7 0 0 0 1" fovy="45"/>
  </worldbody>
  <custom>
    <text name="configuration" data="hybrid"/>
    <text name="description" data="the hybrid rig with extra cameras for presentations (rear_quarter, top, low)"/>
  </custom>
</mujoco>
