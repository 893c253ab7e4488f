<?xml version="1.0"?>
<!-- arm4c: a 4-joint spatial arm for nscli's tests and scenarios (issue 14): joints j1 (base
     yaw) and j4 (wrist roll) are continuous (unbounded; Pinocchio's cos/sin configuration),
     j2 and j3 revolute; collision geometry is meshes only (cylinders as OBJ files), so the
     collision bodies are capsules fitted to them. Uniform solid cylinders. -->
<robot name="arm4c">
  <link name="base_link">
    <inertial><mass value="5"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="j1" type="continuous">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="5"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.024375" ixy="0" ixz="0" iyy="0.024375" iyz="0" izz="0.00375"/>
    </inertial>
    <visual><origin xyz="0 0 0.15"/><geometry><mesh filename="meshes/arm4c_link1.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0.15"/><geometry><mesh filename="meshes/arm4c_link1.obj"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="5"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0274667" ixy="0" ixz="0" iyy="0.0274667" iyz="0" izz="0.0016"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link2.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link2.obj"/></geometry></collision>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="5"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0204594" ixy="0" ixz="0" iyy="0.0204594" iyz="0" izz="0.00091875"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><mesh filename="meshes/arm4c_link3.obj"/></geometry></collision>
  </link>
  <joint name="j4" type="continuous">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="5"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000529167" ixy="0" ixz="0" iyy="0.000529167" iyz="0" izz="0.000225"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><mesh filename="meshes/arm4c_link4.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><mesh filename="meshes/arm4c_link4.obj"/></geometry></collision>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="link4"/><child link="tcp"/><origin xyz="0.05 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
