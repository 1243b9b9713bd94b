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
    <mesh name="object_01_collision_01" content_type="model/obj" file="object_01_collision_01.obj"/>
    <mesh name="object_01_collision_02" content_type="model/obj" file="object_01_collision_02.obj"/>
    <mesh name="object_01_collision_03" content_type="model/obj" file="object_01_collision_03.obj"/>
    <mesh name="object_01_collision_04" content_type="model/obj" file="object_01_collision_04.obj"/>
    <mesh name="object_02_visual" content_type="model/obj" file="object_02_visual.obj"/>
    <mesh name="object_02_collision_00" content_type="model/obj" file="object_02_collision_00.obj"/>
    <mesh name="object_02_collision_01" content_type="model/obj" file="object_02_collision_01.obj"/>
    <mesh name="object_02_collision_02" content_type="model/obj" file="object_02_collision_02.obj"/>
    <mesh name="object_03_visual" content_type="model/obj" file="object_03_visual.obj"/>
    <mesh name="object_03_collision_00" content_type="model/obj" file="object_03_collision_00.obj"/>
    <mesh name="object_03_collision_01" content_type="model/obj" file="object_03_collision_01.obj"/>
    <mesh name="object_04_visual" content_type="model/obj" file="object_04_visual.obj"/>
    <mesh name="object_04_collision_00" content_type="model/obj" file="object_04_collision_00.obj"/>
    <mesh name="object_04_collision_01" content_type="model/obj" file="object_04_collision_01.obj"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.75" type="plane" rgba="0.35 0.35 0.38 1"/>
    <geom name="table_visual" class="visual" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box" rgba="0.62 0.5 0.38 1"/>
    <geom name="table_collision" class="collision" size="0.437626 0.36617 0.02" pos="0.00180282 0.0763952 -0.02" type="box"/>
    <camera name="input_camera" quat="0.95998 0.280067 -5.33964e-06 1.5578e-06" resolution="640 480" pos="-6.16119e-06 -0.353223 0.553841" sensorsize="0.0064 0.0048" focalpixel="615 615"/>
    <light name="key_light" pos="0 0 1.5" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill_light" castshadow="false" pos="-1 -1 1" dir="0.57735 0.57735 -0.57735" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>
    <body name="object_00" pos="-0.169493 0.110294 0.0238725" quat="0.999215 0 0 -0.0396162">
      <inertial pos="0.000184661 0.00121368 -0.00132885" quat="0.419215 0.571309 0.399747 0.581436" mass="0.0833906" diaginertia="6.63763e-05 6.34148e-05 2.49142e-05"/>
      <joint name="object_00_free" type="free"/>
      <geom name="object_00_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.759 0.6067 0.1494 1" mesh="object_00_visual"/>
      <geom name="object_00_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_00_collision_00"/>
    </body>
    <body name="object_01" pos="-0.0902103 -0.0398949 0.0373984" quat="0.96039 0 0 0.278659">
      <inertial pos="0.00182013 0.00920044 -0.00863278" quat="0.617576 -0.255667 0.248816 0.700946" mass="0.0921693" diaginertia="5.98731e-05 5.52127e-05 4.35843e-05"/>
      <joint name="object_01_free" type="free"/>
      <geom name="object_01_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.8027 0.3963 0.0738 1" mesh="object_01_visual"/>
      <geom name="object_01_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_00"/>
      <geom name="object_01_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_01"/>
      <geom name="object_01_collision_02" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_02"/>
      <geom name="object_01_collision_03" class="collision" pos="-3.16587e-17 1.63064e-16 2.42861e-16" quat="1 0 0 0" type="mesh" mesh="object_01_collision_03"/>
      <geom name="object_01_collision_04" class="collision" quat="1 0 0 0" type="mesh" mesh="object_01_collision_04"/>
    </body>
    <body name="object_02" pos="-0.0370679 0.0123502 0.0412181" quat="0.903229 0 0 -0.429158">
      <inertial pos="0.0104983 0.00130265 -0.0104471" quat="-0.0473212 0.621411 -0.0255089 0.781639" mass="0.268319" diaginertia="0.000610067 0.000605504 0.000183178"/>
      <joint name="object_02_free" type="free"/>
      <geom name="object_02_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.4695 0.5054 0.4813 1" mesh="object_02_visual"/>
      <geom name="object_02_collision_00" class="collision" pos="2.35922e-16 -3.93023e-19 1.35308e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_00"/>
      <geom name="object_02_collision_01" class="collision" pos="-3.60822e-16 -1.45283e-17 1.52656e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_01"/>
      <geom name="object_02_collision_02" class="collision" pos="-2.35922e-16 -1.17094e-17 -1.07553e-16" quat="1 0 0 0" type="mesh" mesh="object_02_collision_02"/>
    </body>
    <body name="object_03" pos="0.0515045 0.0937507 0.029107" quat="0.994526 0 0 0.104494">
      <inertial pos="0.000525373 0.00203387 -0.00243406" quat="0.71822 0.0193292 -0.091972 0.68944" mass="0.0454551" diaginertia="1.64138e-05 1.51429e-05 1.2761e-05"/>
      <joint name="object_03_free" type="free"/>
      <geom name="object_03_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.0838 0.1586 0.1582 1" mesh="object_03_visual"/>
      <geom name="object_03_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_03_collision_00"/>
      <geom name="object_03_collision_01" class="collision" quat="1 0 0 0" type="mesh" mesh="object_03_collision_01"/>
    </body>
    <body name="object_04" pos="0.129681 -0.0736073 0.047063" quat="0.998954 0 0 -0.0457311">
      <inertial pos="0.00178933 0.00503688 -0.00391042" quat="0.714081 0.00508354 -0.145716 0.684711" mass="0.237687" diaginertia="0.000254823 0.000230807 0.000210995"/>
      <joint name="object_04_free" type="free"/>
      <geom name="object_04_visual" class="visual" quat="1 0 0 0" type="mesh" rgba="0.5688 0.1628 0.1421 1" mesh="object_04_visual"/>
      <geom name="object_04_collision_00" class="collision" quat="1 0 0 0" type="mesh" mesh="object_04_collision_00"/>
      <geom name="object_04_collision_01" class="collision" pos="-2.64545e-17 -7.45931e-17 3.67761e-16" quat="1 0 0 0" type="mesh" mesh="object_04_collision_01"/>
    </body>
  </worldbody>
</mujoco>
