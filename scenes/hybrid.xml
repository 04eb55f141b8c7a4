<mujoco model="hybrid">
  <!-- Quarter-car rig, hybrid suspension configuration (see README.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="hybrid"/>
  </custom>
</mujoco>
