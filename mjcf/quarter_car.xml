<!-- The quarter-car corner of the afc-mujoco test rig: sprung mass (body) and
     unsprung mass (wheel) on vertical slides, suspension spring and damper
     between them, the active strut in parallel, and the sensors.

     Units: SI (m, kg, N, s).  The masses, stiffnesses and damping here ARE
     the `alleyne_hedrick` set (Alleyne & Hedrick 1995; seed chapters 2-6,
     table of chapter 5): mjcf/params/alleyne_hedrick.toml reads them from this
     file, the other sets of mjcf/params/ override them by name when a
     scenario loads the rig.  Every value and its source is in mjcf/README.md.

     Coordinates: each slide's qpos is the displacement from the LOADED STATIC
     EQUILIBRIUM [m] (the seed measures z_s, z_u from it).  The spring rest
     lengths that make qpos = 0 the equilibrium are computed from the compiled
     masses, stiffnesses and gravity when the rig loads (afc_mujoco/rig/model.py), so
     editing a mass here keeps the equilibrium at zero. -->
<mujoco model="quarter_car">
  <compiler angle="radian" inertiafromgeom="false"/>

  <default>
    <default class="rig">
      <!-- No MuJoCo contact anywhere: the tyre is a unilateral tendon spring. -->
      <geom contype="0" conaffinity="0" group="1"/>
      <joint type="slide" axis="0 0 1" limited="false" damping="0" armature="0"/>
      <site size="0.012" group="3" rgba="1 0.2 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <!-- Sprung mass m_s [kg]: the car body quarter (290 kg, Alleyne & Hedrick 1995). -->
    <body name="sprung_mass" pos="0 0 0.78" childclass="rig">
      <joint name="body_z"/>
      <inertial pos="0 0 0" mass="290" diaginertia="10 10 10"/>
      <geom name="body_block" type="box" size="0.22 0.2 0.08" rgba="0.20 0.45 0.75 1"/>
      <geom name="body_slider" type="box" size="0.04 0.06 0.1" pos="-0.36 0 0" rgba="0.6 0.6 0.6 1"/>
      <geom name="body_arm" type="box" size="0.07 0.02 0.02" pos="-0.29 0 0" rgba="0.6 0.6 0.6 1"/>
      <site name="body_imu" pos="0 0 0"/>
      <site name="strut_top" pos="0.12 0 -0.08"/>
    </body>

    <!-- Unsprung mass m_u [kg]: wheel, hub and half the suspension links (59 kg, Alleyne & Hedrick 1995). -->
    <body name="wheel" pos="0 0 0.30" childclass="rig">
      <joint name="wheel_z"/>
      <inertial pos="0 0 0" mass="59" diaginertia="1 1 1"/>
      <geom name="tyre" type="cylinder" size="0.28 0.09" euler="1.5708 0 0" rgba="0.12 0.12 0.12 1"/>
      <geom name="rim" type="cylinder" size="0.17 0.095" euler="1.5708 0 0" rgba="0.75 0.75 0.78 1"/>
      <geom name="wheel_slider" type="box" size="0.04 0.06 0.08" pos="-0.36 0 0" rgba="0.6 0.6 0.6 1"/>
      <geom name="wheel_arm" type="box" size="0.04 0.02 0.02" pos="-0.30 0 0" rgba="0.6 0.6 0.6 1"/>
      <site name="wheel_imu" pos="0 0 0"/>
      <site name="strut_bottom" pos="0.12 0 0.12"/>
    </body>
  </worldbody>

  <tendon>
    <!-- Suspension: length = z_s - z_u [m] (the suspension deflection; an LVDT
         between body and wheel reads it).  Spring k_s [N/m] and damper
         b_s [N s/m] act along it (16 812 N/m and 1 000 N s/m, Alleyne &
         Hedrick 1995; the seed prints b_s in "N/m/sec").  springlength (rest length) is set at load
         time so that qpos = 0 is the static equilibrium.  Bump stops
         (travel_limit) are a tendon range, off by default. -->
    <!-- Bump stops: a stiff limit constraint (time constant 4 ms, critically
         damped; MuJoCo needs it >= 2 timesteps). -->
    <fixed name="suspension" stiffness="16812" damping="1000" springlength="0" solreflimit="0.004 1">
      <joint joint="body_z" coef="1"/>
      <joint joint="wheel_z" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- The active strut: force f_a [N] along the suspension tendon, positive
         pushes body and wheel apart (seed eq. 1).  The ideal actuator sets its
         control directly; the hydraulic and pneumatic models write it from
         their states every RK4 stage (afc_mujoco/actuation.py). -->
    <motor name="strut" tendon="suspension" gear="1" ctrllimited="false"/>
  </actuator>

  <sensor>
    <!-- Body accelerometer [m/s^2]; reads +g at rest (proper acceleration). -->
    <accelerometer name="body_acc" site="body_imu"/>
    <!-- Wheel accelerometer [m/s^2]. -->
    <accelerometer name="wheel_acc" site="wheel_imu"/>
    <!-- LVDT between body and wheel: suspension deflection z_s - z_u [m]. -->
    <tendonpos name="susp_defl" tendon="suspension"/>
    <!-- LVDT from the rig frame to the body: body displacement z_s [m]. -->
    <jointpos name="body_disp" joint="body_z"/>
    <!-- Load cell in the strut: actuator force [N]. -->
    <actuatorfrc name="f_act" actuator="strut"/>
  </sensor>
</mujoco>
