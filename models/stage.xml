<mujoco model="stage">
  <!-- Floor, lights, cameras and offscreen buffer shared by the scenes in scenes/. -->
  <visual>
    <!-- Chosen for a CPU renderer (llvmpipe): 640x480 offscreen buffer, 1024 shadow map, no
         multisampling; `hybridsusp render --quality high` raises them for a slow, smooth render
         (hybridsusp_mj/render.py), and the renderer sizes the buffer to the video. -->
    <global offwidth="640" offheight="480" azimuth="0" elevation="-10"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <quality shadowsize="1024" offsamples="0"/>
    <map znear="0.01"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.78" rgb2="0.1 0.1 0.12"
             width="512" height="512"/>
    <texture name="floor_grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.26" rgb2="0.28 0.30 0.32"
             width="512" height="512" mark="edge" markrgb="0.4 0.4 0.4"/>
    <material name="floor" texture="floor_grid" texrepeat="8 8" reflectance="0"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0 -0.36" size="4 4 0.5" material="floor" contype="0"
          conaffinity="0" group="2"/>
    <light name="key" pos="2.0 -1.0 3.0" dir="-0.5 0.4 -1" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <light name="fill" pos="-1.5 1.5 2.5" dir="0.4 -0.4 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <!-- corner: along the driving direction onto the linkage plane (the report's front view). -->
    <camera name="corner" pos="2.3 0.55 0.45" xyaxes="0 1 0 0 0 1" fovy="40"/>
    <!-- wheel: close-up of tire, contact patch and ram plate, for wheel hop. -->
    <camera name="wheel" pos="1.2 0.80 0.10" xyaxes="0 1 0 0 0 1" fovy="35"/>
    <!-- strut: close-up of actuator, spring and damper. -->
    <camera name="strut" pos="1.3 0.46 0.55" xyaxes="0 1 0 0 0 1" fovy="40"/>
    <!-- wide: three-quarter view of the whole rig. -->
    <camera name="wide" pos="1.9 -0.9 1.2" xyaxes="0.6 0.8 0 -0.33 0.25 0.91" fovy="50"/>
  </worldbody>
</mujoco>
