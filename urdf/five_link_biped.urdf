<?xml version="1.0"?>
<!--
  Five-link planar biped of Azarbani, Menhaj and Fakharian (2022), Table 1,
  read as in docs/errata.md section 1. See urdf/README.md for provenance
  and conventions. Rooted at the torso; the planar PX-PZ-RY base is added in code.
  Joint limits: paper sec. 3 (absolute angles) converted to these relative joints,
  derivation in five_link_biped.toml. Effort limits are NOT from the paper.
-->
<robot name="five_link_biped">
  <material name="torso"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="leg_left"><color rgba="0.85 0.45 0.2 1"/></material>
  <material name="leg_right"><color rgba="0.35 0.65 0.35 1"/></material>
  <material name="foot"><color rgba="0.2 0.2 0.2 1"/></material>

  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.282" rpy="0 0 0"/>
      <mass value="14.79"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.033"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.243" rpy="0 0 0"/>
      <geometry><box size="0.08 0.2 0.486"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_thigh"/>
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.1" effort="150" velocity="20"/>
  </joint>

  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.066" rpy="0 0 0"/>
      <mass value="5.28"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.033"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.151" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.302"/></geometry>
      <material name="leg_left"/>
    </visual>
  </link>

  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.302" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="3.0" effort="150" velocity="20"/>
  </joint>

  <link name="left_shank">
    <inertial>
      <origin xyz="0 0 -0.143" rpy="0 0 0"/>
      <mass value="2.23"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.033"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.166" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.332"/></geometry>
      <material name="leg_left"/>
    </visual>
  </link>

  <joint name="left_foot_joint" type="fixed">
    <parent link="left_shank"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.332" rpy="0 0 0"/>
  </joint>

  <link name="left_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
  </link>

  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_thigh"/>
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.1" effort="150" velocity="20"/>
  </joint>

  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.066" rpy="0 0 0"/>
      <mass value="5.28"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.033"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.151" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.302"/></geometry>
      <material name="leg_right"/>
    </visual>
  </link>

  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.302" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="3.0" effort="150" velocity="20"/>
  </joint>

  <link name="right_shank">
    <inertial>
      <origin xyz="0 0 -0.143" rpy="0 0 0"/>
      <mass value="2.23"/>
      <inertia ixx="0.033" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.033"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.166" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.332"/></geometry>
      <material name="leg_right"/>
    </visual>
  </link>

  <joint name="right_foot_joint" type="fixed">
    <parent link="right_shank"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.332" rpy="0 0 0"/>
  </joint>

  <link name="right_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
  </link>
</robot>
