<!-- qpik scene: planar two-link arm of the tutorial (written for qpik).
     Hinge axes along world z; L1 = 1.0 m, L2 = 0.8 m; the site `tip` is at
     f(q) = [L1 cos q1 + L2 cos(q1+q2), L1 sin q1 + L2 sin(q1+q2), 0].
     Collision: both links and the floor collide (contype="1" conaffinity="1", the
     default below). The pedestal and the mocap `target` marker do not (0, 0): link1
     turns about the centre of the pedestal's top face, so the two always overlap,
     and link2 (tip at least L1 - L2 = 0.2 m from the axis) cannot reach it. -->
<mujoco model="two_link">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <custom>
    <!-- joint speed limits in rad/s, one per degree of freedom (qpik convention) -->
    <numeric name="velocity_limits" data="3.141592653589793 3.141592653589793"/>
  </custom>
  <!-- joint torque limits in N·m as each joint's actuatorfrcrange (chosen for qpik: at
       full stretch each joint alone reaches its speed limit in under 0.5 s,
       30 N·m / M11 = 7.1 rad/s², 10 N·m / M22 = 27 rad/s²; the vertical hinge axes
       carry no gravity load) -->
  <default>
    <joint type="hinge" axis="0 0 1" range="-3.141592653589793 3.141592653589793"
           damping="0.5" armature="0.01"/>
    <geom contype="1" conaffinity="1" density="500"/>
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
    <light name="top" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" pos="0 0 -0.1" material="grid"/>
    <geom name="pedestal" type="cylinder" size="0.08 0.05" pos="0 0 -0.05"
          rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <body name="link1">
      <joint name="joint1" actuatorfrcrange="-30 30"/>
      <geom name="link1" type="capsule" fromto="0 0 0 1.0 0 0" size="0.04"
            rgba="0.2 0.4 0.8 1"/>
      <body name="link2" pos="1.0 0 0">
        <joint name="joint2" actuatorfrcrange="-10 10"/>
        <geom name="link2" type="capsule" fromto="0 0 0 0.8 0 0" size="0.035"
              rgba="0.9 0.5 0.1 1"/>
        <site name="tip" pos="0.8 0 0" size="0.02" rgba="1 0 0 1"/>
      </body>
    </body>
    <body name="target" mocap="true" pos="1.2 0.8 0">
      <geom name="target" type="sphere" size="0.03" rgba="0 0.8 0 0.5" contype="0"
            conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- torque motors (N·m, gear 1), one per joint, ctrlrange = the joint's
         actuatorfrcrange: qpik.servo writes joint torques into data.ctrl -->
    <motor name="motor1" joint="joint1" ctrlrange="-30 30"/>
    <motor name="motor2" joint="joint2" ctrlrange="-10 10"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.0 1.2"/>
  </keyframe>
</mujoco>
