<mujoco model="slow_active">
  <!-- Quarter-car rig, slow-active suspension configuration (see docs/running.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="slow_active"/>
    <text name="description" data="fixed damper, the slow series actuator does skyhook body control"/>
  </custom>
</mujoco>
