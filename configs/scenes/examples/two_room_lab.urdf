<?xml version="1.0"?>
<!-- A two-room lab as one URDF: made for configs/scenes/README.md's "Bringing a lab in" -->
<robot name="two_room_lab">
  <link name="floor">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 2.5 -0.025"/><geometry><box size="6.2 5.2 0.05"/></geometry><material name="floor"><color rgba="0.5 0.45 0.4 1"/></material></visual>
    <collision><origin xyz="3.0 2.5 -0.025"/><geometry><box size="6.2 5.2 0.05"/></geometry></collision>
  </link>
  <link name="wall_south">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 -0.05 1.25"/><geometry><box size="6.2 0.1 2.5"/></geometry><material name="wall_south"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="3.0 -0.05 1.25"/><geometry><box size="6.2 0.1 2.5"/></geometry></collision>
  </link>
  <link name="wall_north">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 5.05 1.25"/><geometry><box size="6.2 0.1 2.5"/></geometry><material name="wall_north"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="3.0 5.05 1.25"/><geometry><box size="6.2 0.1 2.5"/></geometry></collision>
  </link>
  <link name="wall_west">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="-0.05 2.5 1.25"/><geometry><box size="0.1 5.0 2.5"/></geometry><material name="wall_west"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="-0.05 2.5 1.25"/><geometry><box size="0.1 5.0 2.5"/></geometry></collision>
  </link>
  <link name="wall_east">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="6.05 2.5 1.25"/><geometry><box size="0.1 5.0 2.5"/></geometry><material name="wall_east"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="6.05 2.5 1.25"/><geometry><box size="0.1 5.0 2.5"/></geometry></collision>
  </link>
  <link name="partition_a">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 1.05 1.25"/><geometry><box size="0.1 2.1 2.5"/></geometry><material name="partition_a"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="3.0 1.05 1.25"/><geometry><box size="0.1 2.1 2.5"/></geometry></collision>
  </link>
  <link name="partition_b">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 4.0 1.25"/><geometry><box size="0.1 2.0 2.5"/></geometry><material name="partition_b"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="3.0 4.0 1.25"/><geometry><box size="0.1 2.0 2.5"/></geometry></collision>
  </link>
  <link name="lintel">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 2.55 2.3"/><geometry><box size="0.1 0.9 0.4"/></geometry><material name="lintel"><color rgba="0.85 0.85 0.8 1"/></material></visual>
    <collision><origin xyz="3.0 2.55 2.3"/><geometry><box size="0.1 0.9 0.4"/></geometry></collision>
  </link>
  <link name="ceiling">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="3.0 2.5 2.55"/><geometry><box size="6.2 5.2 0.1"/></geometry><material name="ceiling"><color rgba="0.9 0.9 0.9 1"/></material></visual>
    <collision><origin xyz="3.0 2.5 2.55"/><geometry><box size="6.2 5.2 0.1"/></geometry></collision>
  </link>
  <link name="crate">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="1.5 3.5 0.4"/><geometry><box size="0.8 0.8 0.8"/></geometry><material name="crate"><color rgba="0.6 0.45 0.25 1"/></material></visual>
    <collision><origin xyz="1.5 3.5 0.4"/><geometry><box size="0.8 0.8 0.8"/></geometry></collision>
  </link>
  <link name="bench">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="4.6 1.2 0.45"/><geometry><box size="1.6 0.6 0.9"/></geometry><material name="bench"><color rgba="0.3 0.35 0.5 1"/></material></visual>
    <collision><origin xyz="4.6 1.2 0.45"/><geometry><box size="1.6 0.6 0.9"/></geometry></collision>
  </link>
  <joint name="wall_south_fixed" type="fixed"><parent link="floor"/><child link="wall_south"/></joint>
  <joint name="wall_north_fixed" type="fixed"><parent link="floor"/><child link="wall_north"/></joint>
  <joint name="wall_west_fixed" type="fixed"><parent link="floor"/><child link="wall_west"/></joint>
  <joint name="wall_east_fixed" type="fixed"><parent link="floor"/><child link="wall_east"/></joint>
  <joint name="partition_a_fixed" type="fixed"><parent link="floor"/><child link="partition_a"/></joint>
  <joint name="partition_b_fixed" type="fixed"><parent link="floor"/><child link="partition_b"/></joint>
  <joint name="lintel_fixed" type="fixed"><parent link="floor"/><child link="lintel"/></joint>
  <joint name="ceiling_fixed" type="fixed"><parent link="floor"/><child link="ceiling"/></joint>
  <joint name="crate_fixed" type="fixed"><parent link="floor"/><child link="crate"/></joint>
  <joint name="bench_fixed" type="fixed"><parent link="floor"/><child link="bench"/></joint>
</robot>
