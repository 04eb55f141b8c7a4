<mujoco model="hybrid_corner">
  <!-- Quarter-car test rig with the hybrid suspension strut (CVD damper + series hydraulic
       actuator) on a BMW 7 series type double-wishbone corner. Every number's source is in
       models/README.md. The rig is planar: all revolute axes point along x (driving direction);
       the corner sits at +y, z is up. The default values here are those of
       hybridsusp_mj.rig.RigParams; hybridsusp_mj.rig.build_rig() re-applies parameters and the
       static operating point with MjSpec. The operating point of the defaults (spring preload,
       ram plate height, keyframe "static") is written here by
       hybridsusp_mj.model_statics.write_statics (see models/README.md). -->
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.0005" integrator="implicitfast" jacobian="dense" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="rig">
      <joint damping="0" armature="0"/>
      <geom contype="0" conaffinity="0"/>
      <default class="visual">
        <geom group="2" density="0"/>
      </default>
      <default class="pivot">
        <joint type="hinge" axis="1 0 0" damping="1"/>
      </default>
      <default class="strut_slide">
        <joint type="slide" axis="0 0 1"/>
      </default>
      <default class="force_actuator">
        <general ctrllimited="false" gaintype="fixed" gainprm="1" biastype="affine"
                 biasprm="0 0 0"/>
      </default>
      <default class="closure">
        <equality solref="0.001 1" solimp="0.9999 0.9999 0.001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="chassis" rgba="0.30 0.34 0.40 1"/>
    <material name="arm" rgba="0.55 0.55 0.58 1"/>
    <material name="upright" rgba="0.45 0.40 0.35 1"/>
    <material name="tire" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" rgba="0.75 0.75 0.78 1"/>
    <material name="hydraulic" rgba="0.15 0.35 0.75 1"/>
    <material name="rod" rgba="0.85 0.85 0.88 1"/>
    <material name="damper" rgba="0.80 0.45 0.10 1"/>
    <material name="ram" rgba="0.60 0.15 0.15 1"/>
  </asset>

  <worldbody>
    <!-- Rig frame: vertical guide of the sprung mass (visual only). -->
    <geom name="guide_column" type="box" pos="0 -0.12 0.45" size="0.06 0.04 0.8" material="chassis"
          contype="0" conaffinity="0" group="2"/>
    <body name="chassis" childclass="rig">
      <joint name="heave" type="slide" axis="0 0 1"/>
      <inertial pos="0 0.3 0.75" mass="487.0" diaginertia="40 40 40"/>
      <geom name="chassis_frame" class="visual" type="box" pos="0 0.15 0.75" size="0.35 0.2 0.08"
            material="chassis"/>
      <geom name="chassis_tower" class="visual" type="box" pos="0 0.36 0.76" size="0.12 0.04 0.1"
            material="chassis"/>
      <geom name="lower_bracket" class="visual" type="box" pos="0 0.24 0.35" size="0.16 0.03 0.16"
            material="chassis"/>
      <site name="body_imu" pos="0 0.3 0.75" size="0.02"/>
      <site name="top_mount" pos="0 0.40 0.80" size="0.015"/>

      <body name="lower_arm" pos="0 0.25 0.22">
        <joint name="lower_arm_pivot" class="pivot" range="-0.16329 0.15969" solreflimit="0.004 1"/>
        <inertial pos="0 0.25 -0.01" mass="7.0" diaginertia="0.2 0.15 0.2"/>
        <geom name="lower_arm_front" class="visual" type="capsule" fromto="0.14 0 0 0 0.49 -0.02"
              size="0.018" material="arm"/>
        <geom name="lower_arm_rear" class="visual" type="capsule" fromto="-0.14 0 0 0 0.49 -0.02"
              size="0.018" material="arm"/>
        <site name="bottom_mount_arm" pos="0 0.33 -0.005" size="0.015"/>

        <body name="upright" pos="0 0.49 -0.02">
          <joint name="lower_ball_joint" class="pivot"/>
          <inertial pos="0 0.05 0.175" mass="64.5" diaginertia="1.2 0.9 0.9"/>
          <geom name="knuckle" class="visual" type="capsule" fromto="0 0 0 0 -0.04 0.42"
                size="0.025" material="upright"/>
          <geom name="tire" class="visual" type="cylinder" pos="0 0.06 0.175" zaxis="0 1 0"
                size="0.335 0.12" material="tire"/>
          <geom name="rim" class="visual" type="cylinder" pos="0 0.07 0.175" zaxis="0 1 0"
                size="0.23 0.121" material="rim"/>
          <site name="wheel_center" pos="0 0.06 0.175" size="0.02"/>
          <site name="contact_patch" pos="0 0.06 -0.16" size="0.02"/>
          <site name="upper_ball_joint_upright" pos="0 -0.04 0.42" size="0.012"/>
        </body>
      </body>

      <body name="upper_arm" pos="0 0.42 0.60">
        <joint name="upper_arm_pivot" class="pivot"/>
        <inertial pos="0 0.14 0.01" mass="3.0" diaginertia="0.05 0.03 0.05"/>
        <geom name="upper_arm_front" class="visual" type="capsule" fromto="0.12 0 0 0 0.28 0.02"
              size="0.014" material="arm"/>
        <geom name="upper_arm_rear" class="visual" type="capsule" fromto="-0.12 0 0 0 0.28 0.02"
              size="0.014" material="arm"/>
        <site name="upper_ball_joint_arm" pos="0 0.28 0.02" size="0.012"/>
      </body>

      <!-- Strut frame: z axis from the top mount towards the bottom mount on the lower arm. -->
      <body name="strut_housing" pos="0 0.40 0.80" zaxis="0 0.18 -0.585">
        <joint name="strut_top_mount" class="pivot"/>
        <inertial pos="0 0 0.1" mass="2.0" diaginertia="0.01 0.01 0.002"/>
        <geom name="cylinder" class="visual" type="cylinder" fromto="0 0 0.02 0 0 0.2" size="0.045"
              material="hydraulic"/>

        <body name="actuator_rod" pos="0 0 0.2">
          <joint name="actuator" class="strut_slide" range="0 0.0859" damping="7000.6"
                 solreflimit="0.002 1"/>
          <inertial pos="0 0 0" mass="9.8816" diaginertia="0.02 0.02 0.005"/>
          <geom name="rod" class="visual" type="cylinder" fromto="0 0 -0.15 0 0 0" size="0.012"
                material="rod"/>
          <geom name="upper_spring_seat" class="visual" type="cylinder" fromto="0 0 0 0 0 0.008"
                size="0.06" material="rod"/>
          <site name="upper_spring_seat" pos="0 0 0.008" size="0.01"/>
        </body>

        <body name="damper_tube" pos="0 0 0">
          <joint name="strut" class="strut_slide" damping="4000"/>
          <inertial pos="0 0 0.45" mass="3.5" diaginertia="0.03 0.03 0.002"/>
          <geom name="damper_body" class="visual" type="cylinder" fromto="0 0 0.3 0 0 0.58"
                size="0.028" material="damper"/>
          <geom name="lower_spring_seat" class="visual" type="cylinder" fromto="0 0 0.504 0 0 0.512"
                size="0.06" material="damper"/>
          <site name="lower_spring_seat" pos="0 0 0.504" size="0.01"/>
          <site name="bottom_mount_strut" pos="0 0 0.612066" size="0.015"/>
        </body>
      </body>
    </body>

    <body name="ram_plate" pos="0 0.8 0.06096003146667" gravcomp="1">
      <joint name="ram" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 -0.05" mass="50" diaginertia="1 1 1"/>
      <geom name="ram_plate" class="visual" type="box" pos="0 0 -0.015" size="0.2 0.2 0.015"
            material="ram" group="2" contype="0" conaffinity="0" density="0"/>
      <geom name="ram_piston" class="visual" type="cylinder" fromto="0 0 -0.03 0 0 -0.36"
            size="0.05" material="rod" group="2" contype="0" conaffinity="0" density="0"/>
      <site name="ram_plate_top" pos="0 0 0" size="0.02"/>
    </body>
  </worldbody>

  <equality>
    <connect name="upper_ball_joint" class="closure" site1="upper_ball_joint_upright"
             site2="upper_ball_joint_arm"/>
    <connect name="strut_bottom_mount" class="closure" site1="bottom_mount_strut"
             site2="bottom_mount_arm"/>
    <!-- Locking valve / servo: holds the series actuator at polycoef[0] (m). Active here, so
         the strut carries its load in plain MuJoCo; the simulator releases it when the
         hydraulic cylinder model drives the actuator. -->
    <joint name="actuator_lock" class="closure" joint1="actuator" polycoef="0.04295 0 0 0 0"/>
  </equality>

  <tendon>
    <!-- Primary spring: length change = strut extension - actuator extension (series actuator). -->
    <fixed name="primary_spring" stiffness="82000"
           springlength="-0.003202770980319 0.9967972290197">
      <joint joint="strut" coef="1"/>
      <joint joint="actuator" coef="-1"/>
    </fixed>
    <!-- Visual and measured coil between the spring seats, and the strut between its mounts. -->
    <spatial name="spring_coil" width="0.035" rgba="0.85 0.75 0.1 1">
      <site site="upper_spring_seat"/>
      <site site="lower_spring_seat"/>
    </spatial>
    <spatial name="strut_axis" width="0.003" rgba="1 1 1 0.3">
      <site site="top_mount"/>
      <site site="bottom_mount_arm"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- Forces computed in Python each physics step (hybridsusp_mj.forces): ctrl is the force
         in N, biasprm[2] the element's implicit damping for the step (set by the simulator). -->
    <general name="cylinder" class="force_actuator" joint="actuator"/>
    <general name="damper" class="force_actuator" joint="strut"/>
    <general name="active_force" class="force_actuator" joint="strut"/>
    <!-- Constant parallel support that lets the report's 67 bar hold the design height. -->
    <general name="strut_support" class="force_actuator" joint="strut"/>
    <!-- Road ram: stiff position servo so the scene stands on its own (its keyframe setpoint
         holds the plate under the static wheel load); the simulator prescribes the ram's
         position and velocity directly. -->
    <position name="ram" joint="ram" kp="2e6" kv="4e4" ctrllimited="false"/>
    <!-- Tire: unilateral vertical spring-damper between contact patch and ram plate. -->
    <general name="tire" site="contact_patch" refsite="ram_plate_top" gear="0 0 1 0 0 0"
             gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 -270000 -100"
             forcelimited="true" forcerange="0 1e7" ctrllimited="false"/>
  </actuator>

  <sensor>
    <framelinacc name="body_acc" objtype="site" objname="body_imu"/>
    <framelinacc name="wheel_acc" objtype="site" objname="wheel_center"/>
    <framelinvel name="body_vel" objtype="site" objname="body_imu"/>
    <framelinvel name="wheel_vel" objtype="site" objname="wheel_center"/>
    <framepos name="wheel_rel_pos" objtype="site" objname="wheel_center" reftype="xbody"
              refname="chassis"/>
    <jointpos name="actuator_pos" joint="actuator"/>
    <jointvel name="actuator_vel" joint="actuator"/>
    <tendonpos name="strut_length" tendon="strut_axis"/>
    <tendonvel name="strut_vel" tendon="strut_axis"/>
    <tendonpos name="spring_length" tendon="spring_coil"/>
    <actuatorfrc name="tire_force" actuator="tire"/>
    <actuatorfrc name="cylinder_force" actuator="cylinder"/>
    <actuatorfrc name="damper_force" actuator="damper"/>
    <jointpos name="heave_pos" joint="heave"/>
    <jointpos name="ram_pos" joint="ram"/>
  </sensor>

  <keyframe>
    <key name="static" qpos="0 0 0 0 0 0.04295 0 0"
         ctrl="3166.621 0 0 4597.118313362 0.002829604248 0"/>
  </keyframe>
</mujoco>
