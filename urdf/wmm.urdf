<?xml version="1.0"?>
<robot name="wmm_paper">
  <material name="platform"><color rgba="0.12 0.32 0.85 1.0"/></material>
  <material name="wheel"><color rgba="0.08 0.08 0.08 1.0"/></material>
  <material name="caster"><color rgba="0.5 0.5 0.5 1.0"/></material>
  <material name="link"><color rgba="0.95 0.45 0.05 1.0"/></material>
  <material name="effector"><color rgba="0.85 0.05 0.1 1.0"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0.3 0.0 0.0" rpy="0 0 0"/>
      <mass value="50.0"/>
      <inertia ixx="0.7085" ixy="0" ixz="0" iyy="0.7085" iyz="0" izz="1.417"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0.0 0.1" rpy="0.0 0.0 0.0"/>
      <geometry><box size="0.6499999999999999 0.52 0.12"/></geometry>
      <material name="platform"/>
    </visual>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0.0 0.3 0.1" rpy="0 0 0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="1000.0" velocity="100.0"/>
  </joint>
  <link name="wheel_left_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="wheel"/>
    </visual>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0.0 -0.3 0.1" rpy="0 0 0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="1000.0" velocity="100.0"/>
  </joint>
  <link name="wheel_right_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/>
      <geometry><cylinder radius="0.1" length="0.04"/></geometry>
      <material name="wheel"/>
    </visual>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_link"/>
    <origin xyz="0.6 0.0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="caster_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="caster"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.3 0.0 0.0" rpy="0 0 0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.25" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.03"/>
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.33" rpy="0.0 0.0 0.0"/>
      <geometry><cylinder radius="0.045" length="0.33999999999999997"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.5" rpy="0 0 0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000.0" velocity="100.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.175 0.0 0.0" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.0" ixy="0" ixz="0" iyy="0.036" iyz="0" izz="0.036"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.03" length="0.35"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.35 0.0 0.0" rpy="0 0 0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000.0" velocity="100.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.175 0.0 0.0" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.0" ixy="0" ixz="0" iyy="0.036" iyz="0" izz="0.036"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/>
      <geometry><cylinder radius="0.03" length="0.35"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee_link"/>
    <origin xyz="0.35 0.0 0.0" rpy="0 0 0"/>
  </joint>
  <link name="ee_link">
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="effector"/>
    </visual>
  </link>
</robot>
