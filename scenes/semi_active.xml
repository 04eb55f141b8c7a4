<mujoco model="semi_active">
  <!-- Quarter-car rig, semi-active suspension configuration (see docs/running.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="semi_active"/>
    <text name="description" data="skyhook damper current through the inverse damper map, actuator locked"/>
  </custom>
</mujoco>
