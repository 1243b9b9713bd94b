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
    <mesh name="object_02_base" content_type="model/obj" file="object_02_base.obj"/>
    <mesh name="object_03_visual" content_type="model/obj" file="object_03_visual.obj"/>
    <mesh name="object_03_base" content_type="model/obj" file="object_03_base.obj"/>
    <mesh name="object_04_visual" content_type="model/obj" file="object_04_visual.obj"/>
    <mesh name="object_04_base" content_type="model/obj" file="object_04_base.obj"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.75" type="plane" rgba="0.35 0.35 0.38 1"/>
    <geom name="table_visual" class="visual" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box" rgba="0.62 0.5 0.38 1"/>
    <geom name="table_collision" class="collision" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box"/>
    <camera name="input_camera" quat="0.95998 0.280067 -5.34768e-06 1.56015e-06" resolution="640 480" pos="-6.17047e-06 -0.353223 0.553841" sensorsize="0.0064 0.0048" focalpixel="615 615"/>
    <light name="key_light" pos="0 0 1.5" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill_light" castshadow="false" pos="-1 -1 1" dir="0.57735 0.57735 -0.57735" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>
    <body name="object_00" pos="-0.169852 0.108172 0.0237008" quat="0.999215 0 0 -0.0396163">
      <inertial pos="-0.000191172 0.0046554 -0.00065952" quat="0.505613 0.505613 0.494324 0.494324" mass="0.0636189" diaginertia="4.45314e-05 4.45314e-05 1.45977e-05"/>
      <joint name="object_00_free" type="free"/>
      <geom name="object_00_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.7588 0.6066 0.1494 1" mesh="object_00_visual"/>
      <geom name="object_00_collision" class="collision" size="0.0222432 0.0261012" pos="-0.000191172 0.0046554 -0.00065952" quat="0.505613 0.505613 0.494324 0.494324" type="capsule"/>
      <geom name="object_00_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_00_base"/>
    </body>
    <body name="object_01" pos="-0.0886483 -0.0384557 0.0373984" quat="0.96039 0 0 0.278659">
      <inertial pos="0.00178749 0.00891545 -0.00876312" quat="0.630544 -0.256357 0.25315 0.687466" mass="0.0941485" diaginertia="6.17925e-05 5.67865e-05 4.50002e-05"/>
      <joint name="object_01_free" type="free"/>
      <geom name="object_01_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.8027 0.3963 0.0738 1" mesh="object_01_visual"/>
      <geom name="object_01_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_00"/>
      <geom name="object_01_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_01"/>
      <geom name="object_01_collision_02" class="collision" pos="-1.77809e-17 -1.11022e-16 2.70617e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_02"/>
      <geom name="object_01_collision_03" class="collision" pos="-3.16587e-17 1.63064e-16 2.42861e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_03"/>
      <geom name="object_01_collision_04" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_04"/>
      <geom name="object_01_collision_05" class="collision" pos="-1.45283e-17 1.70003e-16 2.91434e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_05"/>
      <geom name="object_01_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_01_base"/>
    </body>
    <body name="object_02" pos="-0.0381424 0.00990814 0.0389128" quat="0.910873 0 0 -0.412687">
      <inertial pos="0.00983592 0.00149395 -0.0101456" quat="-0.0125869 0.619405 -0.0153149 0.784821" mass="0.206502" diaginertia="0.000408274 0.000400954 0.000114624"/>
      <joint name="object_02_free" type="free"/>
      <geom name="object_02_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.4691 0.505 0.4809 1" mesh="object_02_visual"/>
      <geom name="object_02_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_02_collision_00"/>
      <geom name="object_02_collision_01" class="collision" pos="-2.84495e-16 -9.54098e-18 -1.11022e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_01"/>
      <geom name="object_02_base" class="collision" pos="-4.11997e-18 6.17995e-18 3.19189e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_02_base"/>
    </body>
    <body name="object_03" pos="0.0514181 0.0934242 0.0255423" quat="0.999851 0 0 0.017279">
      <inertial pos="7.931e-05 0.00440467 -0.00102349" mass="0.0333125" diaginertia="8.49058e-06 8.49058e-06 8.307e-06"/>
      <joint name="object_03_free" type="free"/>
      <geom name="object_03_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.0838 0.1585 0.1581 1" mesh="object_03_visual"/>
      <geom name="object_03_collision" class="collision" size="0.0248642 0.0005756" pos="7.93095e-05 0.00440467 -0.00102349" quat="0.99988 0 0 0.0154816" type="capsule"/>
      <geom name="object_03_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_03_base"/>
    </body>
    <body name="object_04" pos="0.129019 -0.0749525 0.0448565" quat="0.998954 0 0 -0.0457311">
      <inertial pos="0.00207644 0.00765169 0.000376327" mass="0.178276" diaginertia="0.000137989 0.000137989 0.000137988"/>
      <joint name="object_04_free" type="free"/>
      <geom name="object_04_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.5688 0.1628 0.1421 1" mesh="object_04_visual"/>
      <geom name="object_04_collision" class="collision" size="0.043989 2e-07" pos="0.00207644 0.00765169 0.000376327" quat="0.999942 0 0 -0.0108001" type="capsule"/>
      <geom name="object_04_base" class="collision" pos="-1.12757e-17 -4.0766e-17 2.28983e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_04_base"/>
    </body>
  </worldbody>
</mujoco>
