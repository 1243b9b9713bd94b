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
    <mesh name="object_00_base" content_type="model/obj" file="object_00_base.obj"/>
    <mesh name="object_01_visual" content_type="model/obj" file="object_01_visual.obj"/>
    <mesh name="object_01_collision_00" content_type="model/obj" file="object_01_collision_00.obj"/>
    <mesh name="object_01_collision_01" content_type="model/obj" file="object_01_collision_01.obj"/>
    <mesh name="object_01_collision_02" content_type="model/obj" file="object_01_collision_02.obj"/>
    <mesh name="object_01_collision_03" content_type="model/obj" file="object_01_collision_03.obj"/>
    <mesh name="object_01_collision_04" content_type="model/obj" file="object_01_collision_04.obj"/>
    <mesh name="object_01_collision_05" content_type="model/obj" file="object_01_collision_05.obj"/>
    <mesh name="object_01_base" content_type="model/obj" file="object_01_base.obj"/>
    <mesh name="object_02_visual" content_type="model/obj" file="object_02_visual.obj"/>
    <mesh name="object_02_collision_00" content_type="model/obj" file="object_02_collision_00.obj"/>
    <mesh name="object_02_collision_01" content_type="model/obj" file="object_02_collision_01.obj"/>
    <mesh name="object_02_collision_02" content_type="model/obj" file="object_02_collision_02.obj"/>
    <mesh name="object_02_base" content_type="model/obj" file="object_02_base.obj"/>
    <mesh name="object_03_visual" content_type="model/obj" file="object_03_visual.obj"/>
    <mesh name="object_03_base" content_type="model/obj" file="object_03_base.obj"/>
    <mesh name="object_04_visual" content_type="model/obj" file="object_04_visual.obj"/>
    <mesh name="object_04_collision_00" content_type="model/obj" file="object_04_collision_00.obj"/>
    <mesh name="object_04_base" content_type="model/obj" file="object_04_base.obj"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.75" type="plane" rgba="0.35 0.35 0.38 1"/>
    <geom name="table_visual" class="visual" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box" rgba="0.62 0.5 0.38 1"/>
    <geom name="table_collision" class="collision" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box"/>
    <camera name="input_camera" quat="0.95998 0.280067 -5.34768e-06 1.56015e-06" resolution="640 480" pos="-6.17047e-06 -0.353223 0.553841" sensorsize="0.0064 0.0048" focalpixel="615 615"/>
    <light name="key_light" pos="0 0 1.5" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill_light" castshadow="false" pos="-1 -1 1" dir="0.57735 0.57735 -0.57735" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>
    <body name="object_00" pos="-0.169493 0.110294 0.0231826" quat="0.999215 0 0 -0.0396162">
      <inertial pos="-0.000262196 0.00286849 -0.000776451" quat="0.496413 0.496413 0.503562 0.503562" mass="0.0754658" diaginertia="6.0215e-05 6.0215e-05 2.03193e-05"/>
      <joint name="object_00_free" type="free"/>
      <geom name="object_00_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.7588 0.6066 0.1494 1" mesh="object_00_visual"/>
      <geom name="object_00_collision" class="collision" size="0.0232057 0.0446078" pos="-0.000262196 0.00286849 -0.000776451" quat="0.496413 0.496413 0.503562 0.503562" type="cylinder"/>
      <geom name="object_00_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_00_base"/>
    </body>
    <body name="object_01" pos="-0.0886483 -0.0384557 0.0361695" quat="0.96039 0 0 0.278659">
      <inertial pos="0.00173257 0.00888296 -0.00752642" quat="0.635647 -0.25945 0.249483 0.682933" mass="0.093988" diaginertia="6.15799e-05 5.67151e-05 4.4767e-05"/>
      <joint name="object_01_free" type="free"/>
      <geom name="object_01_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.8027 0.3963 0.0738 1" mesh="object_01_visual"/>
      <geom name="object_01_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_00"/>
      <geom name="object_01_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_01"/>
      <geom name="object_01_collision_02" class="collision" pos="-1.82146e-17 -1.16226e-16 2.74086e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_02"/>
      <geom name="object_01_collision_03" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_03"/>
      <geom name="object_01_collision_04" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_04"/>
      <geom name="object_01_collision_05" class="collision" pos="-1.17094e-17 1.38778e-16 2.28983e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_05"/>
      <geom name="object_01_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_01_base"/>
    </body>
    <body name="object_02" pos="-0.03863 0.010911 0.040532" quat="0.903229 0 0 -0.429158">
      <inertial pos="0.0102368 0.00127065 -0.00947959" quat="-0.0493758 0.624435 -0.0280209 0.779011" mass="0.272834" diaginertia="0.000617005 0.000613705 0.000186404"/>
      <joint name="object_02_free" type="free"/>
      <geom name="object_02_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.4691 0.505 0.4809 1" mesh="object_02_visual"/>
      <geom name="object_02_collision_00" class="collision" pos="2.63678e-16 -3.41524e-18 1.45717e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_00"/>
      <geom name="object_02_collision_01" class="collision" pos="-2.77556e-16 -1.38778e-17 -1.31839e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_01"/>
      <geom name="object_02_collision_02" class="collision" pos="-3.60822e-16 -1.45283e-17 1.49186e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_02"/>
      <geom name="object_02_base" class="collision" pos="1.00831e-17 -5.31259e-18 3.46945e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_02_base"/>
    </body>
    <body name="object_03" pos="0.0515045 0.0937507 0.0284406" quat="0.994526 0 0 0.104494">
      <inertial pos="0.000822508 0.0041041 -0.0016265" mass="0.0392594" diaginertia="1.10814e-05 1.10814e-05 1.10814e-05"/>
      <joint name="object_03_free" type="free"/>
      <geom name="object_03_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.0838 0.1585 0.1581 1" mesh="object_03_visual"/>
      <geom name="object_03_collision" class="collision" size="0.0265641" pos="0.000822508 0.0041041 -0.0016265" quat="0.997699 0 0 -0.0677919"/>
      <geom name="object_03_base" class="collision" pos="8.45678e-18 -2.6563e-18 2.42861e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_03_base"/>
    </body>
    <body name="object_04" pos="0.129681 -0.0736072 0.0463184" quat="0.998954 0 0 -0.0457311">
      <inertial pos="0.00159703 0.00455847 -0.00365289" quat="0.712084 -0.0122275 -0.111661 0.69305" mass="0.237655" diaginertia="0.000251133 0.000228788 0.000212278"/>
      <joint name="object_04_free" type="free"/>
      <geom name="object_04_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.5688 0.1628 0.1421 1" mesh="object_04_visual"/>
      <geom name="object_04_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_04_collision_00"/>
      <geom name="object_04_base" class="collision" pos="-3.46945e-17 -4.59702e-17 3.60822e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_04_base"/>
    </body>
  </worldbody>
</mujoco>
