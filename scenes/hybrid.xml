<mujoco model="hybrid">
  <!-- Quarter-car rig, hybrid suspension configuration (see docs/running.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="hybrid"/>
    <text name="description" data="skyhook/groundhook damper and the series actuator's body control together (the main job)"/>
  </custom>
</mujoco>
