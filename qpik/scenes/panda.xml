<!-- qpik scene: Franka Emika Panda arm, 7 DoF, no fingers (written for qpik from
     published facts). Kinematics follow the convention of MuJoCo Menagerie's Panda
     (equivalent to Franka's published modified-DH parameters). Masses and centres of
     mass are the published identified values (Gaz et al., RA-L 2019); inertias use
     the diagonal of the published tensors. Geometry is primitive.
     Collision: every geom of the arm, link0 and the floor collides (contype="1"
     conaffinity="1", the default below); the mocap `target` marker does not (0, 0).
     link0 and the floor are both fixed to the world, so MuJoCo never pairs them;
     link0 is kept collidable so the hand can be kept off it. -->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <custom>
    <!-- joint speed limits in rad/s (Franka datasheet) -->
    <numeric name="velocity_limits" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"/>
  </custom>
  <!-- joint torque limits in N·m as each joint's actuatorfrcrange (Franka datasheet:
       87 N·m on joints 1-4, 12 N·m on joints 5-7) -->
  <default>
    <joint type="hinge" axis="0 0 1" damping="1" armature="0.1"/>
    <geom contype="1" conaffinity="1" rgba="0.92 0.92 0.92 1"/>
    <default class="joint_cap">
      <geom type="cylinder" size="0.06 0.06" rgba="0.25 0.25 0.28 1"/>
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
    <body name="link0">
      <inertial pos="-0.041 0 0.05" mass="0.63" diaginertia="0.0032 0.0040 0.0044"/>
      <geom name="link0" type="cylinder" size="0.09 0.07" pos="0 0 0.07"/>
      <body name="link1" pos="0 0 0.333">
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  diaginertia="0.70337 0.70661 0.009117"/>
        <joint name="joint1" actuatorfrcrange="-87 87" range="-2.8973 2.8973"/>
        <geom name="link1" type="capsule" fromto="0 0 -0.19 0 0 -0.06" size="0.06"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    diaginertia="0.007962 0.02811 0.025995"/>
          <joint name="joint2" actuatorfrcrange="-87 87" range="-1.7628 1.7628"/>
          <geom name="joint2" class="joint_cap"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0 -0.25 0" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      diaginertia="0.037242 0.036155 0.01083"/>
            <joint name="joint3" actuatorfrcrange="-87 87" range="-2.8973 2.8973"/>
            <geom name="link3" type="capsule" fromto="0 0 -0.12 0.08 0 0" size="0.055"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        diaginertia="0.025853 0.019552 0.028323"/>
              <joint name="joint4" actuatorfrcrange="-87 87" range="-3.0718 -0.0698"/>
              <geom name="joint4" class="joint_cap" size="0.055 0.06"/>
              <geom name="link4" type="capsule" fromto="0 0 0 -0.08 0.12 0" size="0.055"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          diaginertia="0.035549 0.029474 0.008627"/>
                <joint name="joint5" actuatorfrcrange="-12 12" range="-2.8973 2.8973"/>
                <geom name="link5" type="capsule" fromto="0 0.05 -0.26 0 0 -0.02"
                      size="0.05"/>
                <body name="link6" quat="1 1 0 0">
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            diaginertia="0.001964 0.004354 0.005433"/>
                  <joint name="joint6" actuatorfrcrange="-12 12" range="-0.0175 3.7525"/>
                  <geom name="joint6" class="joint_cap" size="0.05 0.05"/>
                  <geom name="link6" type="capsule" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              diaginertia="0.012516 0.010027 0.004815"/>
                    <joint name="joint7" actuatorfrcrange="-12 12" range="-2.8973 2.8973"/>
                    <geom name="link7" type="cylinder" size="0.045 0.04" pos="0 0 0.06"/>
                    <body name="link8" pos="0 0 0.107">
                      <body name="hand" quat="0.9238795 0 0 -0.3826834">
                        <inertial pos="0 0 0.03" mass="0.73"
                                  diaginertia="0.001 0.0025 0.0017"/>
                        <geom name="hand" type="box" size="0.02 0.1 0.03" pos="0 0 0.03"
                              rgba="0.25 0.25 0.28 1"/>
                        <site name="attachment_site" size="0.01" rgba="1 0 0 1"/>
                        <site name="tcp" pos="0 0 0.1034" size="0.01" rgba="0 0 1 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="target" mocap="true" pos="0.5 0 0.5">
      <geom name="target" type="sphere" size="0.025" rgba="0 0.8 0 0.5" contype="0"
            conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <!-- Adjacent bodies. MuJoCo's parent-child filter spares the children of bodies
         fixed to the world, so it would pair link0 with link1 (the joint1 capsule
         sits in the link0 cylinder: 57 mm deep at every configuration); qpik's
         collision pairs (like mink's) drop every parent-child pair anyway. -->
    <exclude body1="link0" body2="link1"/>
    <!-- Not adjacent, but the primitive link2 capsule and the link4 geoms overlap by
         9.3 mm around the elbow at every configuration (joint3 turns link4 about
         link2's own axis, joint4 about an axis through the overlap): a contact that
         no motion can change, so neither MuJoCo nor qpik pairs them. -->
    <exclude body1="link2" body2="link4"/>
  </contact>
  <actuator>
    <!-- torque motors (N·m, gear 1), one per joint, ctrlrange = the joint's
         actuatorfrcrange: qpik.servo writes joint torques into data.ctrl -->
    <motor name="actuator1" joint="joint1" ctrlrange="-87 87"/>
    <motor name="actuator2" joint="joint2" ctrlrange="-87 87"/>
    <motor name="actuator3" joint="joint3" ctrlrange="-87 87"/>
    <motor name="actuator4" joint="joint4" ctrlrange="-87 87"/>
    <motor name="actuator5" joint="joint5" ctrlrange="-12 12"/>
    <motor name="actuator6" joint="joint6" ctrlrange="-12 12"/>
    <motor name="actuator7" joint="joint7" ctrlrange="-12 12"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0 -1.57079 0 1.57079 -0.7853"/>
  </keyframe>
</mujoco>
