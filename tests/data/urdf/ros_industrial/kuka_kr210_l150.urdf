<?xml version="1.0" ?>
<!--
  Written for ilckit's tests from the robot's published dimensions (datasheet); not a vendor file.
  Conventions follow ROS-Industrial support packages (no inertials, effort=0).

  Robot: KUKA KR 210 L150(-2) (series 2000, 150 kg payload, long arm, floor mounted).
  Source of the numbers: KUKA datasheet "KR 210-2, KR 210 L180-2, KR 210 L150-2" (series 2000):
    A2 height above the mounting face 750 mm; A1-A2 offset 350 mm; A2-A3 1250 mm;
    A3-A4 offset 55 mm (A4 axis below A3 with the arm stretched forward); A3 to wrist point 1500 mm;
    wrist point to flange 230 mm; reach to the wrist point 3100 mm (= 350 + 1250 + sqrt(1500^2 + 55^2)).
    Axis range [deg]: A1 +-185, A2 -140/-5, A3 -120/+155, A4 +-350, A5 +-122.5, A6 +-350.
    Speed [deg/s]:    A1 105,  A2 101,    A3 107,      A4 136,  A5 129,    A6 206.
    (The lengths are firm; the axis ranges and speeds are the series-2000 KR 210 values and were not
    re-checked against an L150-2 sheet: check them against the robot's machine data before relying on them.)
  Zero pose (all joints 0, KUKA axis values): arm stretched forward horizontally, link frames parallel
  to base_link. Note A2 = 0 is just outside this robot's A2 range (-140 .. -5 deg); KUKA's HOME is
  A2 = -90, A3 = +90.
-->
<robot name="kuka_kr210l150">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/base_link.stl"/>
      </geometry>
      <material name="kuka_black">
        <color rgba="0.05 0.05 0.05 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/base_link.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_1.stl"/>
      </geometry>
      <material name="kuka_orange">
        <color rgba="0.96 0.47 0.16 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_1.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_2">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_2.stl"/>
      </geometry>
      <material name="kuka_orange">
        <color rgba="0.96 0.47 0.16 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_2.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_3">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_3.stl"/>
      </geometry>
      <material name="kuka_orange">
        <color rgba="0.96 0.47 0.16 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_3.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_4">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_4.stl"/>
      </geometry>
      <material name="kuka_orange">
        <color rgba="0.96 0.47 0.16 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_4.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_5">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_5.stl"/>
      </geometry>
      <material name="kuka_orange">
        <color rgba="0.96 0.47 0.16 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_5.stl"/>
      </geometry>
    </collision>
  </link>
  <link name="link_6">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/visual/link_6.stl"/>
      </geometry>
      <material name="kuka_flange_gray">
        <color rgba="0.6 0.6 0.6 1"/>
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename="package://kuka_kr210_support/meshes/kr210l150/collision/link_6.stl"/>
      </geometry>
    </collision>
  </link>
  <!-- ROS base_link to KUKA $ROBROOT (robot base coordinate system): the same frame -->
  <link name="base"/>
  <!-- KUKA $FLANGE convention: x along the A6 axis, out of the flange face (attachment frame for end effectors) -->
  <link name="flange"/>
  <!-- REP-199 tool frame: z out of the flange face (the flange's x), x along the flange's -z -->
  <link name="tool0"/>
  <joint name="joint_a1" type="revolute">
    <origin xyz="0 0 0.75" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit effort="0" lower="-3.2288591161895095" upper="3.2288591161895095" velocity="1.8325957145940461"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.443460952792061" upper="-0.08726646259971647" velocity="1.7627825445142729"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin xyz="1.25 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.0943951023931953" upper="2.705260340591211" velocity="1.8675022996339325"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin xyz="1.5 0 -0.055" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit effort="0" lower="-6.1086523819801535" upper="6.1086523819801535" velocity="2.3736477827122884"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" lower="-2.138028333693054" upper="2.138028333693054" velocity="2.251474735072685"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit effort="0" lower="-6.1086523819801535" upper="6.1086523819801535" velocity="3.595378259108319"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <joint name="joint_a6-flange" type="fixed">
    <origin xyz="0.23 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
</robot>
