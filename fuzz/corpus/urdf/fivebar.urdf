<?xml version="1.0"?>
<!--
  The planar five-bar of the paper's simulation study (Table I): proximal
  links of 0.08 m, distal links of 0.15 m, coaxial motors (l5 = 0), 0.1 kg
  links. The mechanism moves in the x-y plane; every joint axis is +z.

  As a URDF tree it is two serial chains from base_link; the loop is closed
  by declaring that the tips of distal_a and distal_b coincide
  (point (0.15, 0, 0) in each distal link's frame). knee_a and knee_b are
  the passive joints solved from the loop; motor_a and motor_b are measured.
  Collision boxes are 0.01 m wide and thick, along each link's x axis.
-->
<robot name="fivebar">
  <link name="base_link"/>

  <joint name="motor_a" type="revolute">
    <parent link="base_link"/>
    <child link="proximal_a"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="2" velocity="30"/>
  </joint>
  <link name="proximal_a">
    <inertial>
      <origin xyz="0.04 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.7e-6" ixy="0" ixz="0" iyy="5.42e-5" iyz="0" izz="5.42e-5"/>
    </inertial>
    <collision>
      <origin xyz="0.04 0 0"/>
      <geometry><box size="0.08 0.01 0.01"/></geometry>
    </collision>
  </link>

  <joint name="knee_a" type="continuous">
    <parent link="proximal_a"/>
    <child link="distal_a"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="distal_a">
    <inertial>
      <origin xyz="0.075 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.7e-6" ixy="0" ixz="0" iyy="1.884e-4" iyz="0" izz="1.884e-4"/>
    </inertial>
    <collision>
      <origin xyz="0.075 0 0"/>
      <geometry><box size="0.15 0.01 0.01"/></geometry>
    </collision>
  </link>

  <joint name="tip_a" type="fixed">
    <parent link="distal_a"/>
    <child link="foot"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
  <link name="foot"/>

  <joint name="motor_b" type="revolute">
    <parent link="base_link"/>
    <child link="proximal_b"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="2" velocity="30"/>
  </joint>
  <link name="proximal_b">
    <inertial>
      <origin xyz="0.04 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.7e-6" ixy="0" ixz="0" iyy="5.42e-5" iyz="0" izz="5.42e-5"/>
    </inertial>
    <collision>
      <origin xyz="0.04 0 0"/>
      <geometry><box size="0.08 0.01 0.01"/></geometry>
    </collision>
  </link>

  <joint name="knee_b" type="continuous">
    <parent link="proximal_b"/>
    <child link="distal_b"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="distal_b">
    <inertial>
      <origin xyz="0.075 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.7e-6" ixy="0" ixz="0" iyy="1.884e-4" iyz="0" izz="1.884e-4"/>
    </inertial>
    <collision>
      <origin xyz="0.075 0 0"/>
      <geometry><box size="0.15 0.01 0.01"/></geometry>
    </collision>
  </link>
</robot>
