<!--
  pushstep adult humanoid: 1.75 m, 72 kg, 16 bodies, 33 hinge DoF, PD servos as position actuators.
  Segment lengths and masses follow de Leva (1996) / Winter fractions of height H and mass M
  (see DESIGN.md section 4). Frames: x forward, y left, z up; every joint axis is chosen so that a
  positive angle is the anatomical motion in the joint's name (flexion, abduction, ...).
  Collision filtering (self-collision off, agents collide) is set by the scene composer, not here.
-->
<mujoco model="pushstep_humanoid">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.008333333333333333" integrator="implicitfast"/>
  <default>
    <default class="body">
      <joint type="hinge" damping="0" armature="0.02" limited="true" solreflimit="0.02 1"/>
      <geom condim="3" friction="1.0 0.02 0.002" margin="0.001" rgba="0.75 0.62 0.5 1"/>
      <site size="0.02" rgba="1 0.2 0.2 1" group="4"/>
      <position inheritrange="1"/>
      <default class="trunk_joint"><position kp="800" kv="80" forcerange="-400 400"/></default>
      <default class="neck_joint"><position kp="80" kv="8" forcerange="-60 60"/></default>
      <default class="shoulder_joint"><position kp="250" kv="25" forcerange="-150 150"/></default>
      <default class="elbow_joint"><position kp="150" kv="15" forcerange="-100 100"/></default>
      <default class="wrist_joint"><position kp="30" kv="3" forcerange="-25 25"/></default>
      <default class="hip_joint"><position kp="1000" kv="100" forcerange="-400 400"/></default>
      <default class="knee_joint"><position kp="1000" kv="100" forcerange="-400 400"/></default>
      <!-- Ankle armature 0.08 (not 0.02): at the 1/120 s step the stiff ankle servo and the foot contact formed a
           limit cycle. A PD-held stance started 0.02 rad off neutral chattered for good (ankle 0.2 rad/s), and the
           chatter walked the feet: 5 cm and up to 22 deg of yaw in 6 s. A policy learned to skate on it. Above 0.04
           the chatter dies out (see tests/test_physics_laws.py). -->
      <default class="ankle_joint"><joint armature="0.08"/><position kp="800" kv="80" forcerange="-300 300"/></default>
      <default class="foot"><geom type="box" rgba="0.25 0.25 0.3 1" friction="1.0 0.02 0.002"/></default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.96" childclass="body">
      <freejoint name="root"/>
      <geom name="pelvis" type="capsule" fromto="0 -0.08 0 0 0.08 0" size="0.09" mass="8.04"/>
      <site name="pelvis" pos="0 0 0"/>

      <body name="lower_trunk" pos="0 0 0.10">
        <joint name="lumbar_flex" axis="0 1 0" range="-30 60"/>
        <joint name="lumbar_lateral" axis="-1 0 0" range="-30 30"/>
        <joint name="lumbar_rot" axis="0 0 1" range="-35 35"/>
        <geom name="lower_trunk" type="capsule" fromto="0 -0.07 0.07 0 0.07 0.07" size="0.10" mass="11.76"/>

        <body name="upper_trunk" pos="0 0 0.17">
          <joint name="thorax_flex" axis="0 1 0" range="-20 40"/>
          <joint name="thorax_lateral" axis="-1 0 0" range="-20 20"/>
          <joint name="thorax_rot" axis="0 0 1" range="-25 25"/>
          <geom name="upper_trunk" type="capsule" fromto="0 -0.085 0.10 0 0.085 0.10" size="0.11" mass="11.49"/>
          <site name="push_back" pos="-0.11 0 0.12"/>
          <site name="left_shoulder" pos="0 0.19 0.205"/>
          <site name="right_shoulder" pos="0 -0.19 0.205"/>

          <body name="head" pos="0 0 0.26">
            <joint name="neck_flex" axis="0 1 0" range="-50 60"/>
            <joint name="neck_lateral" axis="-1 0 0" range="-40 40"/>
            <joint name="neck_rot" axis="0 0 1" range="-70 70"/>
            <geom name="neck" type="capsule" fromto="0 0 0 0 0 0.07" size="0.05" mass="0.5"/>
            <geom name="head" type="sphere" pos="0 0 0.165" size="0.095" mass="4.5"/>
            <site name="head_top" pos="0 0 0.26"/>
          </body>

          <body name="left_upper_arm" pos="0 0.185 0.18">
            <joint name="left_shoulder_flex" axis="0 -1 0" range="-60 180"/>
            <joint name="left_shoulder_abd" axis="1 0 0" range="-20 170"/>
            <joint name="left_shoulder_rot" axis="0 0 1" range="-90 90"/>
            <geom name="left_upper_arm" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.045" mass="1.95"/>
            <body name="left_forearm" pos="0 0 -0.29">
              <joint name="left_elbow_flex" axis="0 -1 0" range="0 150"/>
              <geom name="left_forearm" type="capsule" fromto="0 0 -0.02 0 0 -0.23" size="0.038" mass="1.17"/>
              <body name="left_hand" pos="0 0 -0.256">
                <joint name="left_wrist_flex" axis="-1 0 0" range="-70 70"/>
                <joint name="left_wrist_dev" axis="0 1 0" range="-25 35"/>
                <geom name="left_hand" type="box" pos="0 0 -0.08" size="0.045 0.015 0.08" mass="0.44"/>
                <site name="left_palm" pos="0 -0.015 -0.055" zaxis="0 -1 0"/>
              </body>
            </body>
          </body>

          <body name="right_upper_arm" pos="0 -0.185 0.18">
            <joint name="right_shoulder_flex" axis="0 -1 0" range="-60 180"/>
            <joint name="right_shoulder_abd" axis="-1 0 0" range="-20 170"/>
            <joint name="right_shoulder_rot" axis="0 0 -1" range="-90 90"/>
            <geom name="right_upper_arm" type="capsule" fromto="0 0 -0.02 0 0 -0.27" size="0.045" mass="1.95"/>
            <body name="right_forearm" pos="0 0 -0.29">
              <joint name="right_elbow_flex" axis="0 -1 0" range="0 150"/>
              <geom name="right_forearm" type="capsule" fromto="0 0 -0.02 0 0 -0.23" size="0.038" mass="1.17"/>
              <body name="right_hand" pos="0 0 -0.256">
                <joint name="right_wrist_flex" axis="1 0 0" range="-70 70"/>
                <joint name="right_wrist_dev" axis="0 1 0" range="-25 35"/>
                <geom name="right_hand" type="box" pos="0 0 -0.08" size="0.045 0.015 0.08" mass="0.44"/>
                <site name="right_palm" pos="0 0.015 -0.055" zaxis="0 1 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="left_thigh" pos="0 0.09 -0.032">
        <joint name="left_hip_flex" axis="0 -1 0" range="-30 120"/>
        <joint name="left_hip_abd" axis="1 0 0" range="-30 45"/>
        <joint name="left_hip_rot" axis="0 0 1" range="-45 45"/>
        <geom name="left_thigh" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.07" mass="10.2"/>
        <body name="left_shank" pos="0 0 -0.429">
          <joint name="left_knee_flex" axis="0 1 0" range="0 150"/>
          <geom name="left_shank" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.05" mass="3.12"/>
          <body name="left_foot" pos="0 0 -0.431">
            <joint name="left_ankle_dorsi" class="ankle_joint" axis="0 -1 0" range="-50 25"/>
            <joint name="left_ankle_inv" class="ankle_joint" axis="-1 0 0" range="-25 25"/>
            <geom name="left_foot" class="foot" pos="0.073 0 -0.038" size="0.133 0.048 0.03" mass="0.99"/>
            <site name="left_sole_heel_in" pos="-0.06 -0.048 -0.068"/>
            <site name="left_sole_heel_out" pos="-0.06 0.048 -0.068"/>
            <site name="left_sole_toe_in" pos="0.206 -0.048 -0.068"/>
            <site name="left_sole_toe_out" pos="0.206 0.048 -0.068"/>
          </body>
        </body>
      </body>

      <body name="right_thigh" pos="0 -0.09 -0.032">
        <joint name="right_hip_flex" axis="0 -1 0" range="-30 120"/>
        <joint name="right_hip_abd" axis="-1 0 0" range="-30 45"/>
        <joint name="right_hip_rot" axis="0 0 -1" range="-45 45"/>
        <geom name="right_thigh" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.07" mass="10.2"/>
        <body name="right_shank" pos="0 0 -0.429">
          <joint name="right_knee_flex" axis="0 1 0" range="0 150"/>
          <geom name="right_shank" type="capsule" fromto="0 0 -0.02 0 0 -0.38" size="0.05" mass="3.12"/>
          <body name="right_foot" pos="0 0 -0.431">
            <joint name="right_ankle_dorsi" class="ankle_joint" axis="0 -1 0" range="-50 25"/>
            <joint name="right_ankle_inv" class="ankle_joint" axis="1 0 0" range="-25 25"/>
            <geom name="right_foot" class="foot" pos="0.073 0 -0.038" size="0.133 0.048 0.03" mass="0.99"/>
            <site name="right_sole_heel_in" pos="-0.06 0.048 -0.068"/>
            <site name="right_sole_heel_out" pos="-0.06 -0.048 -0.068"/>
            <site name="right_sole_toe_in" pos="0.206 0.048 -0.068"/>
            <site name="right_sole_toe_out" pos="0.206 -0.048 -0.068"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="trunk_joint" joint="lumbar_flex"/>
    <position class="trunk_joint" joint="lumbar_lateral"/>
    <position class="trunk_joint" joint="lumbar_rot"/>
    <position class="trunk_joint" joint="thorax_flex"/>
    <position class="trunk_joint" joint="thorax_lateral"/>
    <position class="trunk_joint" joint="thorax_rot"/>
    <position class="neck_joint" joint="neck_flex"/>
    <position class="neck_joint" joint="neck_lateral"/>
    <position class="neck_joint" joint="neck_rot"/>
    <position class="shoulder_joint" joint="left_shoulder_flex"/>
    <position class="shoulder_joint" joint="left_shoulder_abd"/>
    <position class="shoulder_joint" joint="left_shoulder_rot"/>
    <position class="elbow_joint" joint="left_elbow_flex"/>
    <position class="wrist_joint" joint="left_wrist_flex"/>
    <position class="wrist_joint" joint="left_wrist_dev"/>
    <position class="shoulder_joint" joint="right_shoulder_flex"/>
    <position class="shoulder_joint" joint="right_shoulder_abd"/>
    <position class="shoulder_joint" joint="right_shoulder_rot"/>
    <position class="elbow_joint" joint="right_elbow_flex"/>
    <position class="wrist_joint" joint="right_wrist_flex"/>
    <position class="wrist_joint" joint="right_wrist_dev"/>
    <position class="hip_joint" joint="left_hip_flex"/>
    <position class="hip_joint" joint="left_hip_abd"/>
    <position class="hip_joint" joint="left_hip_rot"/>
    <position class="knee_joint" joint="left_knee_flex"/>
    <position class="ankle_joint" joint="left_ankle_dorsi"/>
    <position class="ankle_joint" joint="left_ankle_inv"/>
    <position class="hip_joint" joint="right_hip_flex"/>
    <position class="hip_joint" joint="right_hip_abd"/>
    <position class="hip_joint" joint="right_hip_rot"/>
    <position class="knee_joint" joint="right_knee_flex"/>
    <position class="ankle_joint" joint="right_ankle_dorsi"/>
    <position class="ankle_joint" joint="right_ankle_inv"/>
  </actuator>
</mujoco>
