<!-- Transformable quadruped wheelchair (Akamisaka & Nagao, Sensors 2024), MJX-ready MJCF.
     Frame: x forward, y left, z up; trunk origin at the centre of the four hip
     ab/ad joints, at their height. Derivation of every number: README.md. -->
<mujoco model="quadchair">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>

  <!-- Euler with implicit joint damping (eulerdamp): the servo damping is
       joint damping, so MJX and C MuJoCo integrate it identically even when
       the actuator force saturates. -->
  <option timestep="0.005" integrator="Euler" cone="pyramidal"
    solver="Newton" iterations="4" ls_iterations="8"/>

  <!-- MJX only: keep the 24 most penetrating contacts per step (C MuJoCo ignores it). -->
  <custom>
    <numeric name="max_contact_points" data="24"/>
  </custom>

  <default>
    <default class="quadchair">
      <joint damping="0" armature="0.03" frictionloss="0"/>
      <geom contype="0" conaffinity="0" group="1" density="0" rgba="0.25 0.27 0.30 1"/>
      <site group="4"/>
      <default class="link">
        <geom rgba="0.18 0.19 0.21 1"/>
      </default>
      <default class="trunk">
        <geom type="box" rgba="0.80 0.80 0.82 1"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="0" group="3" condim="3" friction="0.8 0.02 0.01"
          rgba="0.9 0.4 0.1 0.5"/>
        <default class="toe">
          <geom type="sphere" size="0.048" rgba="0.08 0.08 0.08 1" group="1"/>
        </default>
        <default class="shank">
          <geom type="capsule" size="0.024" friction="0.5 0.02 0.01" rgba="0.18 0.19 0.21 1" group="1"/>
        </default>
        <default class="wheel_collision">
          <geom type="sphere" size="0.1" friction="1.0 0.02 0.01"/>
        </default>
      </default>
      <default class="tyre">
        <geom type="cylinder" size="0.1 0.025" zaxis="0 1 0" rgba="0.05 0.05 0.05 1"/>
      </default>
      <default class="toe_site">
        <site type="sphere" size="0.01"/>
      </default>
      <default class="hip">
        <joint axis="1 0 0" damping="20"/>
        <position kp="10000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
      <default class="upper1">
        <joint axis="0 1 0" range="-1.5708 3.1416" damping="20"/>
        <position kp="10000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
      <default class="upper2">
        <joint axis="0 0 1" range="-1.5708 1.5708" damping="20"/>
        <position kp="10000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
      <default class="lower">
        <joint axis="0 1 0" range="-2.618 0" damping="20"/>
        <position kp="10000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
      <default class="wheel">
        <joint axis="0 1 0" limited="false"/>
        <velocity kv="5" forcerange="-40 40" ctrlrange="-30 30"/>
      </default>
      <default class="chair">
        <joint axis="0 1 0" damping="100"/>
        <geom rgba="0.12 0.32 0.62 1"/>
        <position kp="10000" forcerange="-1000 1000" inheritrange="1"/>
      </default>
      <default class="passenger">
        <geom type="capsule" group="2" rgba="0.86 0.70 0.58 1"/>
        <site group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.488" childclass="quadchair">
      <freejoint name="root"/>
      <geom name="trunk" class="trunk" size="0.33 0.125 0.072" pos="0.05 0 0" mass="30"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <camera name="track" mode="trackcom" pos="-1.2 -3.2 1.2" xyaxes="0.94 -0.34 0 0.12 0.33 0.94"/>
      <camera name="side" mode="trackcom" pos="0 -3.5 0.4" xyaxes="1 0 0 0 0.1 1"/>
      <!-- Two hemispherical LiDARs (RS-Bpearl class) at hip height, 1 kg base + 1 kg head each. -->
      <body name="lidar_left" pos="0 0.279 0">
        <geom class="link" type="cylinder" size="0.035 0.035" zaxis="0 1 0" pos="0 0.035 0" mass="1"/>
        <body name="lidar_left_head" pos="0 0.07 0">
          <geom name="lidar_left_head" type="sphere" size="0.04" rgba="0.1 0.1 0.1 1" mass="1"/>
          <site name="lidar_left" pos="0 0.034 0" size="0.01"/>
        </body>
      </body>
      <body name="lidar_right" pos="0 -0.279 0">
        <geom class="link" type="cylinder" size="0.035 0.035" zaxis="0 1 0" pos="0 -0.035 0" mass="1"/>
        <body name="lidar_right_head" pos="0 -0.07 0">
          <geom name="lidar_right_head" type="sphere" size="0.04" rgba="0.1 0.1 0.1 1" mass="1"/>
          <site name="lidar_right" pos="0 -0.026 0" size="0.01"/>
        </body>
      </body>
      <body name="FL_hip" pos="0.248 0.144 0">
        <joint name="FL_hip" class="hip" range="-0.7854 0.4363"/>
        <geom class="link" type="cylinder" size="0.045" fromto="0 0 0 0.072 0.08 0" mass="1"/>
        <body name="FL_upper1" pos="0.072 0.08 0">
          <joint name="FL_upper1" class="upper1"/>
          <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0.032 -0.2" mass="1"/>
          <body name="FL_upper2" pos="0 0.032 -0.20184">
            <joint name="FL_upper2" class="upper2"/>
            <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.19816" mass="1"/>
            <body name="FL_lower" pos="0 -0.016 -0.19816">
              <joint name="FL_lower" class="lower"/>
              <geom name="FL_shank" class="shank" fromto="0 0 0 0 0.014 -0.352" mass="0.9"/>
              <body name="FL_toe" pos="0 0.016 -0.4">
                <geom name="FL_toe" class="toe" mass="0.1"/>
                <site name="FL_toe" class="toe_site"/>
              </body>
            </body>
            <body name="FL_wheel" pos="0 0.062 -0.19816">
              <joint name="FL_wheel" class="wheel"/>
              <geom class="tyre" mass="1"/>
              <geom name="FL_wheel" class="wheel_collision"/>
            </body>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.248 -0.144 0">
        <joint name="FR_hip" class="hip" range="-0.4363 0.7854"/>
        <geom class="link" type="cylinder" size="0.045" fromto="0 0 0 0.072 -0.08 0" mass="1"/>
        <body name="FR_upper1" pos="0.072 -0.08 0">
          <joint name="FR_upper1" class="upper1"/>
          <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 -0.032 -0.2" mass="1"/>
          <body name="FR_upper2" pos="0 -0.032 -0.20184">
            <joint name="FR_upper2" class="upper2"/>
            <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.19816" mass="1"/>
            <body name="FR_lower" pos="0 0.016 -0.19816">
              <joint name="FR_lower" class="lower"/>
              <geom name="FR_shank" class="shank" fromto="0 0 0 0 -0.014 -0.352" mass="0.9"/>
              <body name="FR_toe" pos="0 -0.016 -0.4">
                <geom name="FR_toe" class="toe" mass="0.1"/>
                <site name="FR_toe" class="toe_site"/>
              </body>
            </body>
            <body name="FR_wheel" pos="0 -0.062 -0.19816">
              <joint name="FR_wheel" class="wheel"/>
              <geom class="tyre" mass="1"/>
              <geom name="FR_wheel" class="wheel_collision"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.248 0.144 0">
        <joint name="RL_hip" class="hip" range="-0.7854 0.4363"/>
        <geom class="link" type="cylinder" size="0.045" fromto="0 0 0 -0.072 0.08 0" mass="1"/>
        <body name="RL_upper1" pos="-0.072 0.08 0">
          <joint name="RL_upper1" class="upper1"/>
          <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0.032 -0.2" mass="1"/>
          <body name="RL_upper2" pos="0 0.032 -0.20184">
            <joint name="RL_upper2" class="upper2"/>
            <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.19816" mass="1"/>
            <body name="RL_lower" pos="0 -0.016 -0.19816">
              <joint name="RL_lower" class="lower"/>
              <geom name="RL_shank" class="shank" fromto="0 0 0 0 0.014 -0.352" mass="0.9"/>
              <body name="RL_toe" pos="0 0.016 -0.4">
                <geom name="RL_toe" class="toe" mass="0.1"/>
                <site name="RL_toe" class="toe_site"/>
              </body>
            </body>
            <body name="RL_wheel" pos="0 0.062 -0.19816">
              <joint name="RL_wheel" class="wheel"/>
              <geom class="tyre" mass="1"/>
              <geom name="RL_wheel" class="wheel_collision"/>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.248 -0.144 0">
        <joint name="RR_hip" class="hip" range="-0.4363 0.7854"/>
        <geom class="link" type="cylinder" size="0.045" fromto="0 0 0 -0.072 -0.08 0" mass="1"/>
        <body name="RR_upper1" pos="-0.072 -0.08 0">
          <joint name="RR_upper1" class="upper1"/>
          <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 -0.032 -0.2" mass="1"/>
          <body name="RR_upper2" pos="0 -0.032 -0.20184">
            <joint name="RR_upper2" class="upper2"/>
            <geom class="link" type="capsule" size="0.035" fromto="0 0 0 0 0 -0.19816" mass="1"/>
            <body name="RR_lower" pos="0 0.016 -0.19816">
              <joint name="RR_lower" class="lower"/>
              <geom name="RR_shank" class="shank" fromto="0 0 0 0 -0.014 -0.352" mass="0.9"/>
              <body name="RR_toe" pos="0 -0.016 -0.4">
                <geom name="RR_toe" class="toe" mass="0.1"/>
                <site name="RR_toe" class="toe_site"/>
              </body>
            </body>
            <body name="RR_wheel" pos="0 -0.062 -0.19816">
              <joint name="RR_wheel" class="wheel"/>
              <geom class="tyre" mass="1"/>
              <geom name="RR_wheel" class="wheel_collision"/>
            </body>
          </body>
        </body>
      </body>
      <!-- Chair: arm pitch, slider, seat yaw, seat tilt, backrest, footrest, two armrests. -->
      <body name="chair_arm" pos="0.424 0 0.024" childclass="chair">
        <joint name="chair_arm" range="0 0.7854"/>
        <geom type="box" size="0.22 0.03 0.02" pos="-0.2 0 0.03" mass="1"/>
        <body name="chair_slider" pos="-0.012 0 0.055">
          <joint name="chair_slider" type="slide" axis="-1 0 0" range="0 0.325"/>
          <geom type="box" size="0.04 0.04 0.008" mass="0.5"/>
          <body name="chair_yaw" pos="-0.025 0 0.015">
            <joint name="chair_yaw" axis="0 0 1" range="-3.2 3.2"/>
            <geom type="cylinder" size="0.1 0.015" pos="0 0 0.02" mass="0.5"/>
            <body name="chair_seat" pos="0 0 0.06">
              <joint name="chair_seat_tilt" range="-0.7854 0"/>
              <geom type="box" size="0.22 0.225 0.03" pos="0.18 0 0.02" mass="3"/>
              <site name="seat" pos="0.18 0 0.05" size="0.01"/>
              <body name="chair_back" pos="-0.04 0 0.05">
                <joint name="chair_back" axis="0 -1 0" range="-0.3491 1.5708"/>
                <geom type="box" size="0.025 0.225 0.26" pos="-0.025 0 0.26" mass="2"/>
                <body name="chair_armrest_left" pos="0.0 0.25 0.25">
                  <joint name="chair_armrest_left" range="-0.7854 0.7854"/>
                  <geom type="box" size="0.2 0.025 0.02" pos="0.2 0 0" mass="1"/>
                </body>
                <body name="chair_armrest_right" pos="0.0 -0.25 0.25">
                  <joint name="chair_armrest_right" axis="0 -1 0" range="-0.7854 0.7854"/>
                  <geom type="box" size="0.2 0.025 0.02" pos="0.2 0 0" mass="1"/>
                </body>
              </body>
              <body name="chair_footrest" pos="0.40 0 0">
                <joint name="chair_footrest" range="-1.5708 0.5236"/>
                <geom type="box" size="0.015 0.15 0.19" pos="0 0 -0.19" mass="0.6"/>
                <geom type="box" size="0.12 0.19 0.01" pos="0.1 0 -0.385" mass="0.4"/>
              </body>
              <!-- Seated passenger, 1.73 m, strapped to the seat (rigid). Segment masses
                   follow Winter's fractions of 57 kg; the env rescales mass and inertia. -->
              <body name="passenger" pos="0 0 0.05" childclass="passenger">
                <site name="passenger_pelvis" pos="0.10 0 0.10" size="0.02"/>
                <site name="passenger_head" pos="0.08 0 0.74" size="0.02"/>
                <geom name="passenger_torso" size="0.13" fromto="0.10 0 0.14 0.08 0 0.50" mass="28.36"/>
                <geom name="passenger_head" type="sphere" size="0.105" pos="0.08 0 0.74" mass="4.6"/>
                <geom name="passenger_thigh_left" size="0.07" fromto="0.10 0.09 0.08 0.50 0.09 0.09" mass="5.7"/>
                <geom name="passenger_thigh_right" size="0.07" fromto="0.10 -0.09 0.08 0.50 -0.09 0.09" mass="5.7"/>
                <geom name="passenger_shank_left" size="0.05" fromto="0.50 0.09 0.09 0.46 0.09 -0.32" mass="2.65"/>
                <geom name="passenger_shank_right" size="0.05" fromto="0.50 -0.09 0.09 0.46 -0.09 -0.32" mass="2.65"/>
                <geom name="passenger_foot_left" size="0.04" fromto="0.44 0.09 -0.37 0.64 0.09 -0.37" mass="0.83"/>
                <geom name="passenger_foot_right" size="0.04" fromto="0.44 -0.09 -0.37 0.64 -0.09 -0.37" mass="0.83"/>
                <geom name="passenger_upperarm_left" size="0.045" fromto="0.08 0.19 0.48 0.10 0.21 0.22" mass="1.6"/>
                <geom name="passenger_upperarm_right" size="0.045" fromto="0.08 -0.19 0.48 0.10 -0.21 0.22" mass="1.6"/>
                <geom name="passenger_forearm_left" size="0.035" fromto="0.10 0.21 0.22 0.36 0.21 0.23" mass="0.9"/>
                <geom name="passenger_forearm_right" size="0.035" fromto="0.10 -0.21 0.22 0.36 -0.21 0.23" mass="0.9"/>
                <geom name="passenger_hand_left" type="sphere" size="0.045" pos="0.41 0.21 0.23" mass="0.34"/>
                <geom name="passenger_hand_right" type="sphere" size="0.045" pos="0.41 -0.21 0.23" mass="0.34"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip" class="hip"/>
    <position name="FL_upper1" joint="FL_upper1" class="upper1"/>
    <position name="FL_upper2" joint="FL_upper2" class="upper2"/>
    <position name="FL_lower" joint="FL_lower" class="lower"/>
    <position name="FR_hip" joint="FR_hip" class="hip"/>
    <position name="FR_upper1" joint="FR_upper1" class="upper1"/>
    <position name="FR_upper2" joint="FR_upper2" class="upper2"/>
    <position name="FR_lower" joint="FR_lower" class="lower"/>
    <position name="RL_hip" joint="RL_hip" class="hip"/>
    <position name="RL_upper1" joint="RL_upper1" class="upper1"/>
    <position name="RL_upper2" joint="RL_upper2" class="upper2"/>
    <position name="RL_lower" joint="RL_lower" class="lower"/>
    <position name="RR_hip" joint="RR_hip" class="hip"/>
    <position name="RR_upper1" joint="RR_upper1" class="upper1"/>
    <position name="RR_upper2" joint="RR_upper2" class="upper2"/>
    <position name="RR_lower" joint="RR_lower" class="lower"/>
    <velocity name="FL_wheel" joint="FL_wheel" class="wheel"/>
    <velocity name="FR_wheel" joint="FR_wheel" class="wheel"/>
    <velocity name="RL_wheel" joint="RL_wheel" class="wheel"/>
    <velocity name="RR_wheel" joint="RR_wheel" class="wheel"/>
    <position name="chair_arm" joint="chair_arm" class="chair"/>
    <position name="chair_slider" joint="chair_slider" class="chair"/>
    <position name="chair_yaw" joint="chair_yaw" class="chair"/>
    <position name="chair_seat_tilt" joint="chair_seat_tilt" class="chair"/>
    <position name="chair_back" joint="chair_back" class="chair"/>
    <position name="chair_footrest" joint="chair_footrest" class="chair"/>
    <position name="chair_armrest_left" joint="chair_armrest_left" class="chair"/>
    <position name="chair_armrest_right" joint="chair_armrest_right" class="chair"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_acc" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <force name="FL_toe_force" site="FL_toe"/>
    <force name="FR_toe_force" site="FR_toe"/>
    <force name="RL_toe_force" site="RL_toe"/>
    <force name="RR_toe_force" site="RR_toe"/>
    <accelerometer name="passenger_acc" site="passenger_pelvis"/>
    <framequat name="seat_quat" objtype="site" objname="seat"/>
    <accelerometer name="seat_acc" site="seat"/>
    <jointpos name="FL_hip_pos" joint="FL_hip"/>
    <jointpos name="FL_upper1_pos" joint="FL_upper1"/>
    <jointpos name="FL_upper2_pos" joint="FL_upper2"/>
    <jointpos name="FL_lower_pos" joint="FL_lower"/>
    <jointpos name="FL_wheel_pos" joint="FL_wheel"/>
    <jointpos name="FR_hip_pos" joint="FR_hip"/>
    <jointpos name="FR_upper1_pos" joint="FR_upper1"/>
    <jointpos name="FR_upper2_pos" joint="FR_upper2"/>
    <jointpos name="FR_lower_pos" joint="FR_lower"/>
    <jointpos name="FR_wheel_pos" joint="FR_wheel"/>
    <jointpos name="RL_hip_pos" joint="RL_hip"/>
    <jointpos name="RL_upper1_pos" joint="RL_upper1"/>
    <jointpos name="RL_upper2_pos" joint="RL_upper2"/>
    <jointpos name="RL_lower_pos" joint="RL_lower"/>
    <jointpos name="RL_wheel_pos" joint="RL_wheel"/>
    <jointpos name="RR_hip_pos" joint="RR_hip"/>
    <jointpos name="RR_upper1_pos" joint="RR_upper1"/>
    <jointpos name="RR_upper2_pos" joint="RR_upper2"/>
    <jointpos name="RR_lower_pos" joint="RR_lower"/>
    <jointpos name="RR_wheel_pos" joint="RR_wheel"/>
    <jointvel name="FL_hip_vel" joint="FL_hip"/>
    <jointvel name="FL_upper1_vel" joint="FL_upper1"/>
    <jointvel name="FL_upper2_vel" joint="FL_upper2"/>
    <jointvel name="FL_lower_vel" joint="FL_lower"/>
    <jointvel name="FL_wheel_vel" joint="FL_wheel"/>
    <jointvel name="FR_hip_vel" joint="FR_hip"/>
    <jointvel name="FR_upper1_vel" joint="FR_upper1"/>
    <jointvel name="FR_upper2_vel" joint="FR_upper2"/>
    <jointvel name="FR_lower_vel" joint="FR_lower"/>
    <jointvel name="FR_wheel_vel" joint="FR_wheel"/>
    <jointvel name="RL_hip_vel" joint="RL_hip"/>
    <jointvel name="RL_upper1_vel" joint="RL_upper1"/>
    <jointvel name="RL_upper2_vel" joint="RL_upper2"/>
    <jointvel name="RL_lower_vel" joint="RL_lower"/>
    <jointvel name="RL_wheel_vel" joint="RL_wheel"/>
    <jointvel name="RR_hip_vel" joint="RR_hip"/>
    <jointvel name="RR_upper1_vel" joint="RR_upper1"/>
    <jointvel name="RR_upper2_vel" joint="RR_upper2"/>
    <jointvel name="RR_lower_vel" joint="RR_lower"/>
    <jointvel name="RR_wheel_vel" joint="RR_wheel"/>
  </sensor>
</mujoco>
