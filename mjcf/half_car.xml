<!-- The afc-mujoco half-car rig: one car body that heaves and pitches, a front
     and a rear corner (each the quarter car's wheel, suspension, strut and
     sensors under the prefix front_ / rear_), and a road-profile piston under
     each wheel.  Units SI (m, kg, N, s, rad).  See mjcf/README.md.

     The masses, inertia, distances, stiffnesses and damping here ARE the
     `du_zhang` set (mjcf/params/half_car/du_zhang.toml reads them from this
     file); the other sets of mjcf/params/half_car/ override them by name.

     Coordinates: x forward, z up.  The body's two joints are its heave slide
     `heave` [m] and its pitch hinge `pitch` [rad] through the centre of mass
     (the body frame's origin), axis -y so that a positive angle is NOSE UP.
     Every qpos is the displacement from the LOADED STATIC EQUILIBRIUM; the
     spring rest lengths that make qpos = 0 the equilibrium are computed from the
     compiled model when the rig loads (afc_mujoco/halfcar/model.py).

     The distances a (centre of mass to front axle) and b (to rear axle) are
     the pitch coefficients of the suspension tendons: the body at the front
     corner is at heave + a pitch, at the rear at heave - b pitch (the
     half-car model's kinematics, exact here because fixed tendons are linear
     in the joints).  When the rig loads, the wheels, pistons and sensor sites
     are placed at x = +a and x = -b from those coefficients, so editing a
     coefficient moves the geometry with it. -->
<mujoco model="afc_half_car">
  <compiler angle="radian" inertiafromgeom="false"/>

  <!-- RK4 at 1 ms is the default; a scenario's [sim] table overrides both. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="rig">
      <!-- No MuJoCo contact anywhere: the tyres are unilateral tendon springs. -->
      <geom contype="0" conaffinity="0" group="1"/>
      <joint type="slide" axis="0 0 1" limited="false" damping="0" armature="0"/>
      <site size="0.012" group="3" rgba="1 0.2 0.2 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512" rgb1="0.25 0.26 0.28" rgb2="0.3 0.31 0.33"/>
    <material name="grid" texture="grid" texrepeat="8 4" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="2 -3 4" dir="-0.5 0.6 -1" directional="true"/>
    <light name="fill" pos="-3 -1 2" dir="0.6 0.3 -0.6" directional="true" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" size="3.5 2 0.05" pos="0 0 -0.25" material="grid" contype="0" conaffinity="0"/>

    <!-- Car body: sprung mass m [kg] and pitch inertia I [kg m^2] about the
         centre of mass, the y entry of diaginertia (690 kg, 1222 kg m^2: the
         du_zhang set).  The x and z entries (roll, yaw) do not act: the body
         only heaves and pitches.  They equal the pitch moment so that MuJoCo's
         triangle inequality on the principal moments holds for any I > 0; a
         parameter set or `pitch_inertia` override sets all three to I
         (afc_mujoco/halfcar/model.py). -->
    <body name="body" pos="0 0 0.78" childclass="rig">
      <joint name="heave"/>
      <joint name="pitch" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="690" diaginertia="1222 1222 1222"/>
      <geom name="body_shell" type="box" size="1.75 0.45 0.09" rgba="0.20 0.45 0.75 1"/>
      <geom name="body_cabin" type="box" size="0.8 0.4 0.12" pos="-0.1 0 0.21" rgba="0.25 0.5 0.8 1"/>
      <site name="body_cg" pos="0 0 0"/>
      <site name="front_body_imu" pos="1.3 0 0"/>
      <site name="rear_body_imu" pos="-1.5 0 0"/>
    </body>

    <!-- Front unsprung mass [kg] (40 kg: du_zhang). -->
    <body name="front_wheel" pos="1.3 0 0.30" childclass="rig">
      <joint name="front_wheel_z"/>
      <inertial pos="0 0 0" mass="40" diaginertia="1 1 1"/>
      <geom name="front_tyre_geom" type="cylinder" size="0.28 0.09" euler="1.5708 0 0" rgba="0.12 0.12 0.12 1"/>
      <geom name="front_rim" type="cylinder" size="0.17 0.095" euler="1.5708 0 0" rgba="0.75 0.75 0.78 1"/>
      <site name="front_wheel_imu" pos="0 0 0"/>
    </body>
    <!-- Rear unsprung mass [kg] (45 kg: du_zhang). -->
    <body name="rear_wheel" pos="-1.5 0 0.30" childclass="rig">
      <joint name="rear_wheel_z"/>
      <inertial pos="0 0 0" mass="45" diaginertia="1 1 1"/>
      <geom name="rear_tyre_geom" type="cylinder" size="0.28 0.09" euler="1.5708 0 0" rgba="0.12 0.12 0.12 1"/>
      <geom name="rear_rim" type="cylinder" size="0.17 0.095" euler="1.5708 0 0" rgba="0.75 0.75 0.78 1"/>
      <site name="rear_wheel_imu" pos="0 0 0"/>
    </body>

    <!-- Road-profile pistons, one under each wheel: the plate top is the road
         surface; the rig writes each drive force at every RK4 stage so the
         piston follows its road exactly (the rear one the front road delayed
         by wheelbase / speed). -->
    <body name="front_road_piston" pos="1.3 0 0">
      <joint name="front_road_z" type="slide" axis="0 0 1" limited="false"/>
      <inertial pos="0 0 -0.05" mass="20" diaginertia="1 1 1"/>
      <geom name="front_piston_plate" type="box" size="0.18 0.14 0.012" pos="0 0 -0.012" rgba="0.85 0.55 0.15 1" contype="0" conaffinity="0"/>
      <geom name="front_piston_rod" type="cylinder" size="0.03 0.1" pos="0 0 -0.12" rgba="0.8 0.8 0.82 1" contype="0" conaffinity="0"/>
    </body>
    <body name="rear_road_piston" pos="-1.5 0 0">
      <joint name="rear_road_z" type="slide" axis="0 0 1" limited="false"/>
      <inertial pos="0 0 -0.05" mass="20" diaginertia="1 1 1"/>
      <geom name="rear_piston_plate" type="box" size="0.18 0.14 0.012" pos="0 0 -0.012" rgba="0.85 0.55 0.15 1" contype="0" conaffinity="0"/>
      <geom name="rear_piston_rod" type="cylinder" size="0.03 0.1" pos="0 0 -0.12" rgba="0.8 0.8 0.82 1" contype="0" conaffinity="0"/>
    </body>

    <camera name="side" pos="0 -5.5 0.7" xyaxes="1 0 0 0 0.12 1" fovy="40"/>
    <camera name="three_quarter" pos="3.6 -3.8 2.2" xyaxes="0.73 0.68 0 -0.25 0.27 0.93" fovy="40"/>
  </worldbody>

  <tendon>
    <!-- Suspensions: length = body height at the corner - wheel height [m]
         (the corner's suspension deflection).  Spring k_s [N/m] and damper
         b_s [N s/m] along it (front 18 000 N/m, rear 22 000 N/m, both
         1 000 N s/m: du_zhang); rest lengths set at load time.  The pitch
         coefficient is the lever arm: +a front, -b rear [m/rad]. -->
    <fixed name="front_suspension" stiffness="18000" damping="1000" springlength="0">
      <joint joint="heave" coef="1"/>
      <joint joint="pitch" coef="1.3"/>
      <joint joint="front_wheel_z" coef="-1"/>
    </fixed>
    <fixed name="rear_suspension" stiffness="22000" damping="1000" springlength="0">
      <joint joint="heave" coef="1"/>
      <joint joint="pitch" coef="-1.5"/>
      <joint joint="rear_wheel_z" coef="-1"/>
    </fixed>
    <!-- The body's height at each corner [m] (what a body LVDT from the rig
         frame at that corner reads); kinematics only, no force. -->
    <fixed name="front_body_height">
      <joint joint="heave" coef="1"/>
      <joint joint="pitch" coef="1.3"/>
    </fixed>
    <fixed name="rear_body_height">
      <joint joint="heave" coef="1"/>
      <joint joint="pitch" coef="-1.5"/>
    </fixed>
    <!-- Tyres: unilateral springs between wheel and piston, length z_u - z_r
         [m]; springlength="L0 1000" is the quarter car's dead band (pushes
         while compressed, exactly zero once lifted off); L0 = static tyre
         compression, set at load time.  200 000 N/m each (du_zhang). -->
    <fixed name="front_tyre" stiffness="200000" springlength="0 1000">
      <joint joint="front_wheel_z" coef="1"/>
      <joint joint="front_road_z" coef="-1"/>
    </fixed>
    <fixed name="rear_tyre" stiffness="200000" springlength="0 1000">
      <joint joint="rear_wheel_z" coef="1"/>
      <joint joint="rear_road_z" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- The active struts: force [N] along each suspension tendon, positive
         pushes body and wheel apart. -->
    <motor name="front_strut" tendon="front_suspension" gear="1" ctrllimited="false"/>
    <motor name="rear_strut" tendon="rear_suspension" gear="1" ctrllimited="false"/>
    <!-- Drive forces of the road pistons [N]: written every RK4 stage. -->
    <motor name="front_road_drive" joint="front_road_z" gear="1" ctrllimited="false"/>
    <motor name="rear_road_drive" joint="rear_road_z" gear="1" ctrllimited="false"/>
  </actuator>

  <sensor>
    <!-- Each corner: the quarter car's six sensors. -->
    <accelerometer name="front_body_acc" site="front_body_imu"/>
    <accelerometer name="front_wheel_acc" site="front_wheel_imu"/>
    <tendonpos name="front_susp_defl" tendon="front_suspension"/>
    <tendonpos name="front_body_disp" tendon="front_body_height"/>
    <jointpos name="front_road_disp" joint="front_road_z"/>
    <actuatorfrc name="front_f_act" actuator="front_strut"/>
    <accelerometer name="rear_body_acc" site="rear_body_imu"/>
    <accelerometer name="rear_wheel_acc" site="rear_wheel_imu"/>
    <tendonpos name="rear_susp_defl" tendon="rear_suspension"/>
    <tendonpos name="rear_body_disp" tendon="rear_body_height"/>
    <jointpos name="rear_road_disp" joint="rear_road_z"/>
    <actuatorfrc name="rear_f_act" actuator="rear_strut"/>
  </sensor>
</mujoco>
