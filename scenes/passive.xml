<mujoco model="passive">
  <!-- Quarter-car rig, passive suspension configuration (see README.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="passive"/>
  </custom>
</mujoco>
