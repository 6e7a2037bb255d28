<?xml version="1.0"?>
<!-- The 1-DOF robot of Masuya's ZDA-VDDO letter (Fig. 1): a bar turning about the vertical axis. See urdf/README.md. -->
<robot name="vertical_1dof">
  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.9 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.04" length="0.2"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.22"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="5" velocity="30"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.5"/>
      <inertia ixx="5.625e-05" ixy="0" ixz="0" iyy="0.003778125" iyz="0" izz="0.003778125"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.015" length="0.3"/></geometry><material name="blue"/></visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link1"/><child link="ee"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
