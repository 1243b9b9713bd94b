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
    <body name="object_00" pos="-0.169852 0.108172 0.0231826" quat="0.999215 0 0 -0.0396163">
      <inertial pos="-0.00018009 0.00463985 -0.000153346" quat="0.50569 0.50569 0.494244 0.494244" mass="0.063585" diaginertia="4.45368e-05 4.45368e-05 1.45755e-05"/>
      <joint name="object_00_free" type="free"/>
      <geom name="object_00_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.7588 0.6066 0.1494 1" mesh="object_00_visual"/>
      <geom name="object_00_collision" class="collision" size="0.0222313 0.0261311" pos="-0.00018009 0.00463985 -0.000153346" quat="0.50569 0.50569 0.494244 0.494244" type="capsule"/>
      <geom name="object_00_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_00_base"/>
    </body>
    <body name="object_01" pos="-0.0886483 -0.0384557 0.0361695" quat="0.96039 0 0 0.278659">
      <inertial pos="0.00178755 0.00891537 -0.00753371" quat="0.630558 -0.25635 0.253151 0.687456" mass="0.094148" diaginertia="6.17925e-05 5.67866e-05 4.49997e-05"/>
      <joint name="object_01_free" type="free"/>
      <geom name="object_01_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.8027 0.3963 0.0738 1" mesh="object_01_visual"/>
      <geom name="object_01_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_00"/>
      <geom name="object_01_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_01"/>
      <geom name="object_01_collision_02" class="collision" pos="-1.86483e-17 -1.16226e-16 2.74086e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_02"/>
      <geom name="object_01_collision_03" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_03"/>
      <geom name="object_01_collision_04" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_04"/>
      <geom name="object_01_collision_05" class="collision" pos="-1.17094e-17 1.38778e-16 2.28983e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_05"/>
      <geom name="object_01_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_01_base"/>
    </body>
    <body name="object_02" pos="-0.0381424 0.00990814 0.0386685" quat="0.910873 0 0 -0.412687">
      <inertial pos="0.00983513 0.0014931 -0.00990184" quat="-0.0125849 0.619401 -0.015302 0.784825" mass="0.20649" diaginertia="0.000408256 0.000400936 0.000114618"/>
      <joint name="object_02_free" type="free"/>
      <geom name="object_02_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.4691 0.505 0.4809 1" mesh="object_02_visual"/>
      <geom name="object_02_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_02_collision_00"/>
      <geom name="object_02_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_02_collision_01"/>
      <geom name="object_02_base" class="collision" pos="-4.11997e-18 6.17995e-18 3.19189e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_02_base"/>
    </body>
    <body name="object_03" pos="0.0514181 0.0934242 0.0253363" quat="0.999851 0 0 0.017279">
      <inertial pos="8.9105e-05 0.00437209 -0.000821401" mass="0.0333019" diaginertia="8.48576e-06 8.48576e-06 8.30317e-06"/>
      <joint name="object_03_free" type="free"/>
      <geom name="object_03_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.0838 0.1585 0.1581 1" mesh="object_03_visual"/>
      <geom name="object_03_collision" class="collision" size="0.0248629 0.0005728" pos="8.91045e-05 0.00437209 -0.000821401" quat="0.996672 0 0 -0.081521" type="capsule"/>
      <geom name="object_03_base" class="collision" quat="1 0 0 0" type="mesh" density="0" mesh="object_03_base"/>
    </body>
    <body name="object_04" pos="0.129019 -0.0749525 0.0445876" quat="0.998954 0 0 -0.0457311">
      <inertial pos="0.00207644 0.00765169 0.000645235" mass="0.178276" diaginertia="0.000137988 0.000137988 0.000137988"/>
      <joint name="object_04_free" type="free"/>
      <geom name="object_04_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.5688 0.1628 0.1421 1" mesh="object_04_visual"/>
      <geom name="object_04_collision" class="collision" size="0.043989 1e-07" pos="0.00207644 0.00765169 0.000645235" quat="0.999195 0 0 0.0401193" type="capsule"/>
      <geom name="object_04_base" class="collision" pos="-6.50521e-18 -4.0766e-17 2.28983e-16" quat="1 0 0 0" type="mesh" density="0" mesh="object_04_base"/>
    </body>
  </worldbody>
</mujoco>
