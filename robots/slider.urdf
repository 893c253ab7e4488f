<?xml version="1.0"?>
<!-- Dietrich et al. 2012, Fig. 2: a 1 kg mass sliding along x toward a wall -->
<robot name="slider">
  <link name="base"/>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="mass"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
  <link name="mass">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>
  </link>
</robot>
