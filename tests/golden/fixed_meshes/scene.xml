<mujoco model="real2sim_scene">
  <compiler angle="radian" meshdir="meshes" inertiafromgeom="false"/>

  <option impratio="10" integrator="implicitfast" cone="elliptic"/>

  <visual>
    <global offheight="640"/>
  </visual>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
    </default>
    <default class="collision">
      <geom group="3" friction="0.8"/>
    </default>
  </default>

  <asset>
    <mesh name="object_00_visual" content_type="model/obj" file="object_00_visual.obj"/>
    <mesh name="object_00_collision_00" content_type="model/obj" file="object_00_collision_00.obj"/>
    <mesh name="object_01_visual" content_type="model/obj" file="object_01_visual.obj"/>
    <mesh name="object_01_collision_00" content_type="model/obj" file="object_01_collision_00.obj"/>
    <mesh name="object_02_visual" content_type="model/obj" file="object_02_visual.obj"/>
    <mesh name="object_02_collision_00" content_type="model/obj" file="object_02_collision_00.obj"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.75" type="plane" rgba="0.35 0.35 0.38 1"/>
    <geom name="table_visual" class="visual" size="0.35 0.35 0.02" pos="0 0 -0.02" type="box" rgba="0.62 0.5 0.38 1"/>
    <geom name="table_collision" class="collision" size="0.35 0.35 0.02" pos="0 0 -0.02" type="box"/>
    <camera name="input_camera" resolution="320 240" pos="0 0 0.6" sensorsize="0.0032 0.0024" focalpixel="300 300"/>
    <light name="key_light" pos="0 0 1.5" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill_light" castshadow="false" pos="-1 -1 1" dir="0.57735 0.57735 -0.57735" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>
    <body name="object_00" pos="-0.1 0 0.03">
      <inertial pos="0 0 0" mass="0.108" diaginertia="6.48e-05 6.48e-05 6.48e-05"/>
      <joint name="object_00_free" type="free"/>
      <geom name="object_00_visual" class="visual" type="mesh" rgba="0.8 0.2 0.2 1" mesh="object_00_visual"/>
      <geom name="object_00_collision_00" class="collision" type="mesh" mesh="object_00_collision_00"/>
    </body>
    <body name="object_01" pos="0.1 0 0.02">
      <inertial pos="0 0 0" quat="0.5 0.5 -0.5 0.5" mass="0.112" diaginertia="8.30667e-05 7.46667e-05 3.82667e-05"/>
      <joint name="object_01_free" type="free"/>
      <geom name="object_01_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.2 0.8 0.2 1" mesh="object_01_visual"/>
      <geom name="object_01_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_00"/>
    </body>
    <body name="object_02" pos="0 0.1 0.05">
      <inertial pos="0 0 0" mass="0.0838574" diaginertia="8.85347e-05 8.85347e-05 3.73072e-05"/>
      <joint name="object_02_free" type="free"/>
      <geom name="object_02_visual" class="visual" type="mesh" rgba="0.2 0.2 0.8 1" mesh="object_02_visual"/>
      <geom name="object_02_collision_00" class="collision" type="mesh" mesh="object_02_collision_00"/>
    </body>
  </worldbody>
</mujoco>
