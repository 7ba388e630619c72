<!-- qpik scene: the tutorial's planar two-link arm in a vertical plane, where gravity
     loads it (written for qpik). The links, masses, damping and armature are those of
     two_link.xml; the hinge axes are along world -y, so the arm moves in the x-z plane
     and the site `tip` is at
       [x, z] = f(q) = [L1 cos q1 + L2 cos(q1+q2), L1 sin q1 + L2 sin(q1+q2)],  y = 0,
     L1 = 1.0 m, L2 = 0.8 m, with the shoulder at the world origin (q1 = 0: link1
     horizontal; q1 = pi/2: straight up).
     Collision: both links and the floor collide (contype="1" conaffinity="1", the
     default below); the floor lies 2 m below the shoulder, out of reach (L1 + L2 =
     1.8 m). The post and the mocap `target` marker do not collide (0, 0). -->
<mujoco model="two_link_vertical">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <custom>
    <!-- joint speed limits in rad/s, one per degree of freedom (qpik convention) -->
    <numeric name="velocity_limits" data="3.141592653589793 3.141592653589793"/>
  </custom>
  <!-- joint torque limits in N·m as each joint's actuatorfrcrange (chosen for qpik):
       holding the arm stretched out horizontally takes 35.4 N·m at joint1 and
       6.4 N·m at joint2 (the links' weight, 26.0 N and 16.0 N, at their centres);
       80 and 20 N·m leave more than twice that, and what is left accelerates each
       joint alone at full stretch to its speed limit in under 0.5 s. -->
  <default>
    <joint type="hinge" axis="0 -1 0" range="-3.141592653589793 3.141592653589793"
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
    <light name="top" pos="0 -3 4" dir="0 0.6 -0.8" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" pos="0 0 -2.0" material="grid"/>
    <geom name="post" type="cylinder" size="0.05 1.0" pos="0 0.12 -1.0"
          rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <body name="link1">
      <joint name="joint1" actuatorfrcrange="-80 80"/>
      <geom name="link1" type="capsule" fromto="0 0 0 1.0 0 0" size="0.04"
            rgba="0.2 0.4 0.8 1"/>
      <body name="link2" pos="1.0 0 0">
        <joint name="joint2" actuatorfrcrange="-20 20"/>
        <geom name="link2" type="capsule" fromto="0 0 0 0.8 0 0" size="0.035"
              rgba="0.9 0.5 0.1 1"/>
        <site name="tip" pos="0.8 0 0" size="0.02" rgba="1 0 0 1"/>
      </body>
    </body>
    <body name="target" mocap="true" pos="1.2 0 0.8">
      <geom name="target" type="sphere" size="0.03" rgba="0 0.8 0 0.5" contype="0"
            conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- torque motors (N·m, gear 1), one per joint, ctrlrange = the joint's
         actuatorfrcrange: qpik.servo writes joint torques into data.ctrl -->
    <motor name="motor1" joint="joint1" ctrlrange="-80 80"/>
    <motor name="motor2" joint="joint2" ctrlrange="-20 20"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.0 1.2"/>
  </keyframe>
</mujoco>
