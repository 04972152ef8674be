<?xml version="1.0"?>
<!-- KUKA LBR-IV (LWR 4) written for spg-workbench from public figures; see README.md beside this file. -->
<robot name="lbr4">
  <material name="orange"><color rgba="1.0 0.5 0.0 1.0"/></material>
  <material name="grey"><color rgba="0.6 0.6 0.6 1.0"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1.0"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00223333333" ixy="0" ixz="0" iyy="0.00223333333" iyz="0" izz="0.00245"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.0137250625" ixy="0" ixz="0" iyy="0.0137250625" iyz="0" izz="0.00735"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2005"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2005"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.0681818182" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.0177030372" ixy="0" ixz="0" iyy="0.0177030372" iyz="0" izz="0.00688227273"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.0118516667" ixy="0" ixz="0" iyy="0.0118516667" iyz="0" izz="0.00637"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0 0.0659393064" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.0147862956" ixy="0" ixz="0" iyy="0.0147862956" iyz="0" izz="0.00595760694"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.195"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.195"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.00790875" ixy="0" ixz="0" iyy="0.00790875" iyz="0" izz="0.00441"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.195"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.195"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.003136" ixy="0" ixz="0" iyy="0.003136" iyz="0" izz="0.003136"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
    </collision>
  </link>
  <link name="link_7">
    <inertial>
      <origin xyz="0 0 0.053" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000243333333" ixy="0" ixz="0" iyy="0.000243333333" iyz="0" izz="0.00032"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.053" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.053" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <joint name="flange_joint" type="fixed">
    <parent link="link_7"/><child link="flange"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.0624038462" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.000297369483" ixy="0" ixz="0" iyy="0.000297369483" iyz="0" izz="1.59615385e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.085"/></geometry>
      <material name="dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.085"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.015"/></geometry>
    </collision>
  </link>
  <link name="tool_tip"/>
  <joint name="tool_tip_joint" type="fixed">
    <parent link="tool"/><child link="tool_tip"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <joint name="a1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705973" upper="2.96705973" velocity="1.91986218" effort="176"/>
  </joint>
  <joint name="a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="1.91986218" effort="176"/>
  </joint>
  <joint name="a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705973" upper="2.96705973" velocity="2.23402144" effort="100"/>
  </joint>
  <joint name="a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="2.23402144" effort="100"/>
  </joint>
  <joint name="a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0.195" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705973" upper="2.96705973" velocity="3.56047167" effort="100"/>
  </joint>
  <joint name="a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.195" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="3.21140582" effort="38"/>
  </joint>
  <joint name="a7" type="revolute">
    <parent link="link_6"/><child link="link_7"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705973" upper="2.96705973" velocity="3.21140582" effort="38"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="flange"/><child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
