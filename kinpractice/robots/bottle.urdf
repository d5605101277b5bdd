<?xml version="1.0"?>
<!-- The pouring bottle (reduced liquid model): inside sections z 0-0.2 m radius 42 mm, z 0.2-0.25 m radius 13 mm (the last is the neck, its top the mouth), wall 3 mm; collision = solid cylinders of the outer profile. Empty mass 0.35 kg; the task sets mass and inertia (solid cylinder, radius 0.045 m, height 0.25 m) to bottle + liquid at run time. Link frame = centre of mass, 0.1 m above the inside of the bottom, +z towards the mouth.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_bottle">
  <link name="bottle">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.35"/><inertia ixx="0.0020001041666666665" ixy="0.0" ixz="0.0" iyy="0.0020001041666666665" iyz="0.0" izz="0.00035437500000000004"/></inertial>
    <contact><lateral_friction value="0.8"/><restitution value="0.0"/></contact>
    <visual><origin xyz="0.0 0.0 -0.0015000000000000013" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.045000000000000005" length="0.203"/></geometry><material name="bottle_colour"><color rgba="0.35 0.75 0.45 0.55"/></material></visual>
    <visual><origin xyz="0.0 0.0 0.125" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.016" length="0.04999999999999999"/></geometry><material name="bottle_colour"><color rgba="0.35 0.75 0.45 0.55"/></material></visual>
    <collision><origin xyz="0.0 0.0 -0.0015000000000000013" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.045000000000000005" length="0.203"/></geometry></collision>
    <collision><origin xyz="0.0 0.0 0.125" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.016" length="0.04999999999999999"/></geometry></collision>
  </link>
</robot>
