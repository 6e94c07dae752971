<!-- The afc-mujoco test rig scene: the quarter-car corner (quarter_car.xml),
     the road-profile generator piston under the wheel, the tyre between them,
     the rig frame, lights and cameras.  Units SI.  See mjcf/README.md. -->
<mujoco model="afc_rig">
  <include file="quarter_car.xml"/>

  <!-- RK4 at 1 ms is the default; a scenario's [sim] table overrides both. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512" rgb1="0.25 0.26 0.28" rgb2="0.3 0.31 0.33"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.5 -2 3" dir="-0.5 0.6 -1" directional="true"/>
    <light name="fill" pos="-2 -1 2" dir="0.6 0.3 -0.6" directional="true" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0 -0.25" material="grid" contype="0" conaffinity="0"/>

    <!-- Rig frame (visual only): base, two posts, cross beam, slide rails. -->
    <geom name="frame_base" type="box" size="0.55 0.3 0.02" pos="0 0 -0.23" rgba="0.35 0.35 0.38 1" contype="0" conaffinity="0"/>
    <geom name="post_left" type="box" size="0.03 0.03 0.7" pos="-0.45 0 0.45" rgba="0.35 0.35 0.38 1" contype="0" conaffinity="0"/>
    <geom name="post_right" type="box" size="0.03 0.03 0.7" pos="0.45 0 0.45" rgba="0.35 0.35 0.38 1" contype="0" conaffinity="0"/>
    <geom name="beam" type="box" size="0.48 0.03 0.03" pos="0 0 1.15" rgba="0.35 0.35 0.38 1" contype="0" conaffinity="0"/>
    <geom name="rail" type="cylinder" size="0.012 0.6" pos="-0.36 0.07 0.5" rgba="0.8 0.8 0.82 1" contype="0" conaffinity="0"/>

    <!-- Road-profile generator: a hydraulic piston whose plate top is the
         road surface.  Its slide follows z_r(t) exactly: the rig computes the
         drive force that gives the prescribed acceleration at every RK4 stage
         (afc_mujoco/task.py), so position, velocity and acceleration follow
         the road, not a lagging servo. -->
    <body name="road_piston" pos="0 0 0">
      <joint name="road_z" type="slide" axis="0 0 1" limited="false"/>
      <inertial pos="0 0 -0.05" mass="20" diaginertia="1 1 1"/>
      <geom name="piston_plate" type="box" size="0.18 0.14 0.012" pos="0 0 -0.012" rgba="0.85 0.55 0.15 1" contype="0" conaffinity="0"/>
      <geom name="piston_rod" type="cylinder" size="0.03 0.1" pos="0 0 -0.12" rgba="0.8 0.8 0.82 1" contype="0" conaffinity="0"/>
    </body>
    <geom name="piston_cylinder" type="cylinder" size="0.06 0.06" pos="0 0 -0.17" rgba="0.35 0.35 0.38 1" contype="0" conaffinity="0"/>

    <camera name="side" pos="0 -2.6 0.55" xyaxes="1 0 0 0 0.2 1" fovy="40"/>
    <camera name="three_quarter" pos="1.8 -1.9 1.3" xyaxes="0.73 0.68 0 -0.25 0.27 0.93" fovy="40"/>
  </worldbody>

  <tendon>
    <!-- Tyre: a unilateral linear spring k_t [N/m] between wheel and piston.
         Length = z_u - z_r [m] (tyre deflection from equilibrium, the seed's
         z_u - z_r).  springlength="L0 1000" is a dead band: the spring pushes
         with k_t (L0 - length) while compressed (length < L0) and exactly zero
         once the wheel lifts off (length >= L0).  L0 = static tyre compression,
         set at load time from (m_s + m_u) g / k_t.  k_t = 190 000 N/m (Alleyne
         & Hedrick 1995, printed k_u in the seed). -->
    <fixed name="tyre" stiffness="190000" springlength="0 1000">
      <joint joint="wheel_z" coef="1"/>
      <joint joint="road_z" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- Drive force of the road piston [N]: written every RK4 stage so the
         piston's acceleration equals z_r''(t).  Not a controller input. -->
    <motor name="road_drive" joint="road_z" gear="1" ctrllimited="false"/>
  </actuator>

  <sensor>
    <!-- LVDT on the road piston: road displacement z_r [m]. -->
    <jointpos name="road_disp" joint="road_z"/>
  </sensor>

  <keyframe>
    <!-- The loaded static equilibrium (all displacements zero). -->
    <key name="equilibrium" qpos="0 0 0" qvel="0 0 0"/>
  </keyframe>
</mujoco>
