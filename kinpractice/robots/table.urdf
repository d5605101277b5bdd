<?xml version="1.0"?>
<!-- The pouring table: 0.7 x 0.9 m, top at 0.75 m, static (mass 0). Link frame at the box centre (place it at z = 0.375 m to stand on the floor).
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_table">
  <link name="table">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <contact><lateral_friction value="0.8"/><restitution value="0.0"/></contact>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.7 0.9 0.75"/></geometry><material name="table_colour"><color rgba="0.6 0.45 0.3 1.0"/></material></visual>
    <collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.7 0.9 0.75"/></geometry></collision>
  </link>
</robot>
