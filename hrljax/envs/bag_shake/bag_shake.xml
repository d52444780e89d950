<!--
  Bag shaking (knot paper Sec. III, CQ paper Sec. 4.2) for the MJX backend of
  hrljax.envs.bag_shake (see mjx.py for every modelling choice).

  Units: metres, kilograms, seconds. The scene is drawn at the default settings
  (gripper at the centre state 0.5 m above the table, bag 0.25 m long, 10 g objects);
  the environment rewrites the lengths and masses it is given on the mjx.Model inside
  the traced function, so these numbers are only the defaults.

  Speed (DESIGN.md, MJX sharp edges): every geom has contype = conaffinity = 0 and the
  only contacts are the five explicit object/table pairs, frictionless (condim 1: the
  scale reads only the vertical force; env setting mjx_table_contact); no cylinders; one
  sphere per object; slide joints for the objects (a point mass on a table needs no
  rotation); Newton solver, one iteration with one line-search step, warm-started (env
  settings mjx_iterations, mjx_ls_iterations, mjx_warmstart, written on the model by the
  environment). The bag is visual only: it carries no contact.
-->
<mujoco model="bag_shake">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" solver="Newton" iterations="1"
          ls_iterations="1" cone="pyramidal" gravity="0 0 -9.81"/>
  <size memory="1M"/>

  <visual>
    <global offwidth="640" offheight="480" azimuth="135" elevation="-15"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0" condim="3"/>
    <joint limited="false" armature="0"/>
  </default>

  <asset>
    <material name="table" rgba="0.72 0.62 0.48 1"/>
    <material name="steel" rgba="0.55 0.57 0.62 1"/>
    <material name="bag" rgba="0.85 0.85 0.95 0.55"/>
    <material name="knot" rgba="0.25 0.35 0.85 1"/>
    <material name="grip" rgba="0.2 0.2 0.2 1"/>
  </asset>

  <worldbody>
    <light pos="0.3 -0.3 1.5" dir="-0.2 0.2 -1"/>
    <camera name="side" pos="0.85 0 0.36" xyaxes="0 1 0 -0.15 0 1" fovy="50"/>
    <!-- looking along Y, for trajectories that shake along X (a knot turned towards X) -->
    <camera name="front" pos="0 -0.85 0.36" xyaxes="1 0 0 0 0.15 1" fovy="50"/>
    <!-- the table top is the scale's platform: the objects' contact forces on it are its reading -->
    <geom name="table" type="plane" size="0.4 0.4 0.01" material="table"/>

    <!-- position-controlled gripper: three slide joints, qpos = displacement from the centre state -->
    <body name="gripper" pos="0 0 0.5">
      <joint name="grip_x" type="slide" axis="1 0 0"/>
      <joint name="grip_y" type="slide" axis="0 1 0"/>
      <joint name="grip_z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.002 0.002 0.002"/>
      <geom name="grip_body" type="box" size="0.04 0.03 0.02" pos="0 0 0.02" material="grip"/>
      <geom name="grip_jaw_a" type="box" size="0.035 0.004 0.012" pos="0 0.012 -0.01" material="grip"/>
      <geom name="grip_jaw_b" type="box" size="0.035 0.004 0.012" pos="0 -0.012 -0.01" material="grip"/>

      <!-- the bag, held at its bottom, opening (closed by the knot) facing down: a pendulum -->
      <body name="bag" pos="0 0 0">
        <joint name="swing_x" type="hinge" axis="1 0 0" damping="0.001"/>
        <joint name="swing_y" type="hinge" axis="0 1 0" damping="0.001"/>
        <inertial pos="0 0 -0.125" mass="0.005" diaginertia="2.6e-5 2.6e-5 1e-6"/>
        <geom name="bag_film" type="ellipsoid" size="0.045 0.045 0.125" pos="0 0 -0.125" material="bag"/>
        <!-- the knot: its long side drawn along the knot axis (Y at knot_axis_deg = 0) -->
        <geom name="knot" type="box" size="0.008 0.02 0.006" pos="0 0 -0.25" material="knot"/>
      </body>
    </body>

    <!-- five identical objects (the paper's screws), resting on the knot while it is closed -->
    <body name="obj0" pos="0.000 0.000 0.25">
      <joint name="obj0_x" type="slide" axis="1 0 0"/>
      <joint name="obj0_y" type="slide" axis="0 1 0"/>
      <joint name="obj0_z" type="slide" axis="0 0 1"/>
      <geom name="obj0" type="sphere" size="0.006" mass="0.01" material="steel"/>
    </body>
    <body name="obj1" pos="0.012 0.000 0.25">
      <joint name="obj1_x" type="slide" axis="1 0 0"/>
      <joint name="obj1_y" type="slide" axis="0 1 0"/>
      <joint name="obj1_z" type="slide" axis="0 0 1"/>
      <geom name="obj1" type="sphere" size="0.006" mass="0.01" material="steel"/>
    </body>
    <body name="obj2" pos="0.000 0.012 0.25">
      <joint name="obj2_x" type="slide" axis="1 0 0"/>
      <joint name="obj2_y" type="slide" axis="0 1 0"/>
      <joint name="obj2_z" type="slide" axis="0 0 1"/>
      <geom name="obj2" type="sphere" size="0.006" mass="0.01" material="steel"/>
    </body>
    <body name="obj3" pos="-0.012 0.000 0.25">
      <joint name="obj3_x" type="slide" axis="1 0 0"/>
      <joint name="obj3_y" type="slide" axis="0 1 0"/>
      <joint name="obj3_z" type="slide" axis="0 0 1"/>
      <geom name="obj3" type="sphere" size="0.006" mass="0.01" material="steel"/>
    </body>
    <body name="obj4" pos="0.000 -0.012 0.25">
      <joint name="obj4_x" type="slide" axis="1 0 0"/>
      <joint name="obj4_y" type="slide" axis="0 1 0"/>
      <joint name="obj4_z" type="slide" axis="0 0 1"/>
      <geom name="obj4" type="sphere" size="0.006" mass="0.01" material="steel"/>
    </body>
  </worldbody>

  <contact>
    <pair condim="1" geom1="obj0" geom2="table"/>
    <pair condim="1" geom1="obj1" geom2="table"/>
    <pair condim="1" geom1="obj2" geom2="table"/>
    <pair condim="1" geom1="obj3" geom2="table"/>
    <pair condim="1" geom1="obj4" geom2="table"/>
  </contact>

  <equality>
    <!-- the closed knot holds each object at the bottom of the bag; released when it opens -->
    <connect name="hold0" body1="obj0" body2="bag" anchor="0 0 0"/>
    <connect name="hold1" body1="obj1" body2="bag" anchor="0 0 0"/>
    <connect name="hold2" body1="obj2" body2="bag" anchor="0 0 0"/>
    <connect name="hold3" body1="obj3" body2="bag" anchor="0 0 0"/>
    <connect name="hold4" body1="obj4" body2="bag" anchor="0 0 0"/>
  </equality>

  <actuator>
    <!-- the servo of the gripper: force = kp (ctrl - q) - kv qdot; the environment sets kp, kv
         from servo_hz and adds velocity and acceleration feed-forward through ctrl -->
    <general name="servo_x" joint="grip_x" biastype="affine" gainprm="4165" biasprm="0 -4165 -132.6"/>
    <general name="servo_y" joint="grip_y" biastype="affine" gainprm="4165" biasprm="0 -4165 -132.6"/>
    <general name="servo_z" joint="grip_z" biastype="affine" gainprm="4165" biasprm="0 -4165 -132.6"/>
  </actuator>
</mujoco>
