<?xml version="1.0"?>
<!-- A 3-DOF arm with a two-finger gripper whose second finger mimics the
     first (multiplier -2, offset 0.01), a mimic of a mimic (third finger),
     a continuous wrist, a joint without <limit>, and fixed frames. Written
     for velcontact's tests. -->
<robot name="mimic_gripper">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3" rpy="0.1 -0.2 0.3"/>
    <axis xyz="0 1 1"/>
    <limit lower="-2" upper="2.5" effort="10" velocity="3"/>
  </joint>
  <link name="upper">
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision>
  </link>
  <joint name="elbow_mount" type="fixed">
    <parent link="upper"/><child link="elbow_frame"/>
    <origin xyz="0.02 0 0.3" rpy="0 0.4 0"/>
  </joint>
  <link name="elbow_frame"/>
  <joint name="elbow" type="revolute">
    <parent link="elbow_frame"/><child link="fore"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <link name="fore">
    <collision><origin xyz="0 0 0.1"/><geometry><capsule radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <joint name="wrist" type="continuous">
    <parent link="fore"/><child link="palm"/>
    <origin xyz="0 0.01 0.25" rpy="0.3 0 -0.5"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="palm">
    <collision><geometry><sphere radius="0.04"/></geometry></collision>
    <collision name="palm_mesh"><geometry><mesh filename="package://gripper_description/meshes/palm.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
  <joint name="finger_1" type="prismatic">
    <parent link="palm"/><child link="finger_1_link"/>
    <origin xyz="0.02 0 0.05"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="finger_1_link"><collision><geometry><box size="0.01 0.02 0.04"/></geometry></collision></link>
  <joint name="finger_2" type="prismatic">
    <parent link="palm"/><child link="finger_2_link"/>
    <origin xyz="-0.02 0 0.05"/>
    <axis xyz="0 1 0"/>
    <mimic joint="finger_1" multiplier="-2" offset="0.01"/>
    <limit lower="-0.1" upper="0.1" effort="20" velocity="0.2"/>
  </joint>
  <link name="finger_2_link"/>
  <joint name="finger_3" type="revolute">
    <parent link="finger_2_link"/><child link="finger_3_link"/>
    <origin xyz="0 0 0.03"/>
    <axis xyz="0 0 1"/>
    <mimic joint="finger_2" multiplier="3"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="finger_3_link"/>
</robot>
