<?xml version="1.0"?>
<!-- The throwing target: an open basket, inner radius 0.15 m, wall 10 mm (16 boxes), height 0.12 m, bottom 10 mm; static. Link frame at the centre of its underside on the floor. The task measures landings on its exact surfaces (kinpractice.tasks.throwing.flight); this body is drawn.
     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->
<robot name="kinpractice_basket">
  <link name="basket">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.155 0.0 0.06" rpy="0.0 0.0 0.0"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.14320132753924944 0.05931593201658891 0.06" rpy="0.0 0.0 0.39269908169872414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.10960155108391487 0.10960155108391485 0.06" rpy="0.0 0.0 0.7853981633974483"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.059315932016588926 0.14320132753924944 0.06" rpy="0.0 0.0 1.1780972450961724"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="9.491012693391988e-18 0.155 0.06" rpy="0.0 0.0 1.5707963267948966"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.059315932016588906 0.14320132753924944 0.06" rpy="0.0 0.0 1.9634954084936207"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.10960155108391485 0.10960155108391487 0.06" rpy="0.0 0.0 2.356194490192345"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.14320132753924944 0.05931593201658893 0.06" rpy="0.0 0.0 2.748893571891069"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.155 1.8982025386783976e-17 0.06" rpy="0.0 0.0 3.141592653589793"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.14320132753924947 -0.0593159320165889 0.06" rpy="0.0 0.0 3.5342917352885173"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.1096015510839149 -0.10960155108391485 0.06" rpy="0.0 0.0 3.9269908169872414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-0.059315932016589 -0.1432013275392494 0.06" rpy="0.0 0.0 4.319689898685965"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="-2.847303808017596e-17 -0.155 0.06" rpy="0.0 0.0 4.71238898038469"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.05931593201658895 -0.14320132753924944 0.06" rpy="0.0 0.0 5.105088062083414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.10960155108391484 -0.1096015510839149 0.06" rpy="0.0 0.0 5.497787143782138"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.1432013275392494 -0.05931593201658901 0.06" rpy="0.0 0.0 5.890486225480862"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <visual><origin xyz="0.0 0.0 0.005" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.16" length="0.01"/></geometry><material name="basket_colour"><color rgba="0.3 0.55 0.3 1.0"/></material></visual>
    <collision><origin xyz="0.155 0.0 0.06" rpy="0.0 0.0 0.0"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.14320132753924944 0.05931593201658891 0.06" rpy="0.0 0.0 0.39269908169872414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.10960155108391487 0.10960155108391485 0.06" rpy="0.0 0.0 0.7853981633974483"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.059315932016588926 0.14320132753924944 0.06" rpy="0.0 0.0 1.1780972450961724"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="9.491012693391988e-18 0.155 0.06" rpy="0.0 0.0 1.5707963267948966"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.059315932016588906 0.14320132753924944 0.06" rpy="0.0 0.0 1.9634954084936207"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.10960155108391485 0.10960155108391487 0.06" rpy="0.0 0.0 2.356194490192345"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.14320132753924944 0.05931593201658893 0.06" rpy="0.0 0.0 2.748893571891069"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.155 1.8982025386783976e-17 0.06" rpy="0.0 0.0 3.141592653589793"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.14320132753924947 -0.0593159320165889 0.06" rpy="0.0 0.0 3.5342917352885173"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.1096015510839149 -0.10960155108391485 0.06" rpy="0.0 0.0 3.9269908169872414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-0.059315932016589 -0.1432013275392494 0.06" rpy="0.0 0.0 4.319689898685965"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="-2.847303808017596e-17 -0.155 0.06" rpy="0.0 0.0 4.71238898038469"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.05931593201658895 -0.14320132753924944 0.06" rpy="0.0 0.0 5.105088062083414"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.10960155108391484 -0.1096015510839149 0.06" rpy="0.0 0.0 5.497787143782138"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.1432013275392494 -0.05931593201658901 0.06" rpy="0.0 0.0 5.890486225480862"/><geometry><box size="0.01 0.07166283388769398 0.12"/></geometry></collision>
    <collision><origin xyz="0.0 0.0 0.005" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.16" length="0.01"/></geometry></collision>
  </link>
</robot>
