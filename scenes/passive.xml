<mujoco model="passive">
  <!-- Quarter-car rig, passive suspension configuration (see docs/running.md, "Scenes"). -->
  <include file="../models/hybrid_corner.xml"/>
  <include file="../models/stage.xml"/>
  <custom>
    <text name="configuration" data="passive"/>
    <text name="description" data="damper at a fixed 0.6 A, series actuator locked: the baseline"/>
  </custom>
</mujoco>
