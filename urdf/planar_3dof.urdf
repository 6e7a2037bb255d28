<?xml version="1.0"?>
<!-- Section VI robot of Garofalo, Ott, Albu-Schaeffer (semidefinite Lyapunov). See urdf/README.md. -->
<robot name="planar_3dof">
  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="orange"><color rgba="0.95 0.5 0.1 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0 0 0.425"/><geometry><box size="0.08 0.08 0.85"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.85" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="60" velocity="20"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.25"/><mass value="1.0"/>
      <inertia ixx="0.02105833333" ixy="0" ixz="0" iyy="0.02105833333" iyz="0" izz="0.00045"/></inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.03" length="0.5"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="60" velocity="20"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.25"/><mass value="1.0"/>
      <inertia ixx="0.02105833333" ixy="0" ixz="0" iyy="0.02105833333" iyz="0" izz="0.00045"/></inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.03" length="0.5"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="60" velocity="20"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.15"/><mass value="0.6"/>
      <inertia ixx="0.004635" ixy="0" ixz="0" iyy="0.004635" iyz="0" izz="0.00027"/></inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/><child link="ee"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
