<?xml version="1.0" ?>
<!--
  Written for ilckit's tests from the robot's published dimensions (datasheet); not a vendor file.
  Conventions follow ROS-Industrial support packages (no inertials, effort=0).

  Robot: ABB IRB 140 (6 kg payload, 810 mm reach, floor mounted; IRC5 version).
  Source of the numbers: ABB product specification / datasheet "IRB 140":
    axis 2 height above the base mounting face 352 mm; axis 1-axis 2 offset 70 mm;
    axis 2-axis 3 360 mm; axis 3 to wrist centre 380 mm (no axis 3-axis 4 offset);
    wrist centre to flange 65 mm; reach to the wrist centre 810 mm (= 70 + 360 + 380).
    Axis range [deg]: 1 +-180, 2 -90/+110, 3 -230/+50, 4 +-200, 5 +-115, 6 +-400.
    Speed [deg/s]:    1 200,   2 200,     3 260,      4 360,   5 360,   6 450.
  Zero pose (all joints 0, ABB axis values): upper arm vertical, forearm horizontal pointing forward,
  link frames parallel to base_link (ABB's calibration position). base is ABB's base frame.
-->
<robot name="abb_irb140">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/base_link.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/base_link.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_1.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_1.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_2.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_2.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_3.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_3.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_4.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_4.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_5.stl"/>
      </geometry>
      <material name="abb_orange">
        <color rgba="1 0.43 0 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_5.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/visual/link_6.stl"/>
      </geometry>
      <material name="abb_black">
        <color rgba="0.15 0.15 0.15 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://abb_irb140_support/meshes/irb140/collision/link_6.stl"/>
      </geometry>
    </collision>
  </link>
  <!-- ROS base_link to the ABB base frame: the same frame -->
  <link name="base"/>
  <!-- ROS-Industrial flange frame: x along axis 6, out of the flange face (attachment frame for end effectors); tool0 below is ABB's tool0 -->
  <link name="flange"/>
  <!-- REP-199 tool frame: z out of the flange face (the flange's x), x along the flange's -z -->
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" lower="-3.141592653589793" upper="3.141592653589793" velocity="3.490658503988659"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.07 0 0.352" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-1.5707963267948966" upper="1.9198621771937625" velocity="3.490658503988659"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.36" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-4.014257279586958" upper="0.8726646259971648" velocity="4.537856055185257"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="1 0 0"/>
    <limit effort="0" lower="-3.490658503988659" upper="3.490658503988659" velocity="6.283185307179586"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0.38 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.007128639793479" upper="2.007128639793479" velocity="6.283185307179586"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.065 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="1 0 0"/>
    <limit effort="0" lower="-6.981317007977318" upper="6.981317007977318" velocity="7.853981633974483"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
</robot>
