<?xml version="1.0"?>
<!--
  A 3-joint articulated arm for a user's own-robot example: base yaw (z), shoulder and elbow
  pitch (y). Links 0.40 m and 0.35 m long on a 0.30 m column. Gravity (-z) loads the shoulder
  and the elbow. Controlled coordinates: the tool's position, task = "xyz".
-->
<robot name="arm3">
  <material name="grey"><color rgba="0.4 0.4 0.42 1"/></material>
  <material name="teal"><color rgba="0.1 0.6 0.6 1"/></material>
  <material name="sand"><color rgba="0.85 0.7 0.4 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><cylinder radius="0.09" length="0.06"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="yaw" type="revolute">
    <parent link="base_link"/><child link="column"/>
    <origin xyz="0 0 0.06"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="40" velocity="2.0"/>
  </joint>
  <link name="column">
    <inertial>
      <origin xyz="0 0 0.12"/>
      <mass value="2.0"/>
      <inertia ixx="0.0126" ixy="0" ixz="0" iyy="0.0126" iyz="0" izz="0.0025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.12"/>
      <geometry><cylinder radius="0.05" length="0.24"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="column"/><child link="upper_arm"/>
    <origin xyz="0 0 0.24"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="40" velocity="2.0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.0346" iyz="0" izz="0.0346"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry>
      <material name="teal"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="15" velocity="3.0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0157" iyz="0" izz="0.0157"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.03" length="0.35"/></geometry>
      <material name="sand"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="forearm"/><child link="tool"/>
    <origin xyz="0.35 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
