<mujoco model="fully_active">
  <!-- Quarter-car rig, fully-active suspension configuration (see README.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="fully_active"/>
  </custom>
</mujoco>
