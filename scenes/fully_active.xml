<mujoco model="fully_active">
  <!-- Quarter-car rig, fully-active suspension configuration (see docs/running.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="fully_active"/>
    <text name="description" data="fixed damper and an ideal 25 Hz parallel force actuator (4 kN limit): the reference"/>
  </custom>
</mujoco>
