<!-- qpik scene: Universal Robots UR5e (written for qpik from published facts).
     Kinematics follow the convention of MuJoCo Menagerie's UR5e model (positions in m,
     quaternions w x y z, relative to the parent body); masses and inertias are the
     published UR5e link parameters. Geometry is primitive (capsules, cylinders).
     Collision: every geom of the arm, the base and the floor collides (contype="1"
     conaffinity="1", the default below); the mocap `target` marker does not (0, 0).
     The base and the floor are both fixed to the world, so MuJoCo never pairs them;
     the base is kept collidable so the wrist can be kept off it. -->
<mujoco model="ur5e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <custom>
    <!-- joint speed limits in rad/s (UR5e datasheet: 180 deg/s on every joint) -->
    <numeric name="velocity_limits"
             data="3.141592653589793 3.141592653589793 3.141592653589793
                   3.141592653589793 3.141592653589793 3.141592653589793"/>
  </custom>
  <!-- joint torque limits in N·m as each joint's actuatorfrcrange (UR5e datasheet:
       150 N·m on the base, shoulder and elbow, 28 N·m on the wrists) -->
  <default>
    <joint type="hinge" axis="0 1 0" range="-6.283185307179586 6.283185307179586"
           damping="1" armature="0.1"/>
    <geom contype="1" conaffinity="1" rgba="0.7 0.72 0.75 1"/>
    <default class="joint_cap">
      <geom type="cylinder" rgba="0.25 0.45 0.75 1"/>
    </default>
  </default>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid"/>
    <body name="base" quat="1 0 0 1">
      <inertial pos="0 0 0" mass="4" diaginertia="0.00443333 0.00443333 0.0072"/>
      <geom name="base" type="cylinder" size="0.075 0.045" pos="0 0 0.045"/>
      <body name="shoulder_link" pos="0 0 0.163">
        <inertial pos="0 0 0" mass="3.7" diaginertia="0.0102675 0.0102675 0.00666"/>
        <joint name="shoulder_pan_joint" actuatorfrcrange="-150 150" axis="0 0 1"/>
        <geom name="shoulder" class="joint_cap" size="0.06 0.07" pos="0 0.07 0"
              quat="1 1 0 0"/>
        <body name="upper_arm_link" pos="0 0.138 0" quat="1 0 1 0">
          <inertial pos="0 0 0.2125" mass="8.393"
                    diaginertia="0.133886 0.133886 0.0151074"/>
          <joint name="shoulder_lift_joint" actuatorfrcrange="-150 150"/>
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0 0 0.425" size="0.05"/>
          <body name="forearm_link" pos="0 -0.131 0.425">
            <inertial pos="0 0 0.196" mass="2.275"
                      diaginertia="0.0311796 0.0311796 0.004095"/>
            <joint name="elbow_joint" actuatorfrcrange="-150 150" range="-3.141592653589793 3.141592653589793"/>
            <geom name="elbow" class="joint_cap" size="0.05 0.06" pos="0 0.06 0"
                  quat="1 1 0 0"/>
            <geom name="forearm" type="capsule" fromto="0 0 0 0 0 0.392" size="0.04"/>
            <body name="wrist_1_link" pos="0 0 0.392" quat="1 0 1 0">
              <inertial pos="0 0.127 0" mass="1.219"
                        diaginertia="0.0025599 0.0025599 0.0021942"/>
              <joint name="wrist_1_joint" actuatorfrcrange="-28 28"/>
              <geom name="wrist_1" class="joint_cap" size="0.04 0.06" pos="0 0.067 0"
                    quat="1 1 0 0"/>
              <body name="wrist_2_link" pos="0 0.127 0">
                <inertial pos="0 0 0.1" mass="1.219"
                          diaginertia="0.0025599 0.0025599 0.0021942"/>
                <joint name="wrist_2_joint" actuatorfrcrange="-28 28" axis="0 0 1"/>
                <geom name="wrist_2" class="joint_cap" size="0.04 0.05" pos="0 0 0.05"/>
                <body name="wrist_3_link" pos="0 0 0.1">
                  <inertial pos="0 0.0771 0" quat="1 0 0 1" mass="0.1889"
                            diaginertia="9.89041e-05 9.89041e-05 0.0001321"/>
                  <joint name="wrist_3_joint" actuatorfrcrange="-28 28"/>
                  <geom name="wrist_3" class="joint_cap" size="0.04 0.045"
                        pos="0 0.055 0" quat="1 1 0 0" rgba="0.4 0.4 0.4 1"/>
                  <site name="attachment_site" pos="0 0.1 0" quat="-1 1 0 0"
                        size="0.01" rgba="1 0 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="target" mocap="true" pos="0.4 0.2 0.5">
      <geom name="target" type="sphere" size="0.025" rgba="0 0.8 0 0.5" contype="0"
            conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <!-- Adjacent bodies. MuJoCo's parent-child filter spares the children of bodies
         fixed to the world, so it would pair the base with the shoulder; qpik's
         collision pairs (like mink's) drop every parent-child pair. Excluding it
         here makes MuJoCo's contacts and qpik's pairs agree. -->
    <exclude body1="base" body2="shoulder_link"/>
  </contact>
  <actuator>
    <!-- torque motors (N·m, gear 1), one per joint, ctrlrange = the joint's
         actuatorfrcrange: qpik.servo writes joint torques into data.ctrl -->
    <motor name="shoulder_pan" joint="shoulder_pan_joint" ctrlrange="-150 150"/>
    <motor name="shoulder_lift" joint="shoulder_lift_joint" ctrlrange="-150 150"/>
    <motor name="elbow" joint="elbow_joint" ctrlrange="-150 150"/>
    <motor name="wrist_1" joint="wrist_1_joint" ctrlrange="-28 28"/>
    <motor name="wrist_2" joint="wrist_2_joint" ctrlrange="-28 28"/>
    <motor name="wrist_3" joint="wrist_3_joint" ctrlrange="-28 28"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="-1.5707963267948966 -1.5707963267948966 1.5707963267948966
                           -1.5707963267948966 -1.5707963267948966 0"/>
  </keyframe>
</mujoco>
