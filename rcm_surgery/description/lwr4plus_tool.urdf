<?xml version="1.0"?>
<!--
  KUKA LWR 4+ with a straight laparoscopic tool: the single robot description of rcm_surgery.
  pinocchio (the controllers' model) and MuJoCo (the plant) are both built from this file.

  Kinematics, limits and inertias: CentroEPiaggio/kuka-lwr lwr_description/model/kuka_lwr.urdf.xacro
  (box approximations, not identified values); see docs/reference.md section 1.
  Every link frame has its origin on its driving joint and is aligned with the base at q = 0.
  Velocity limits (deg/s): 110 110 128 128 204 184 184; torque limits (N m): 176 176 100 100 100 38 38
  (CentroEPiaggio; unverified against KUKA's data sheet).

  Tool: flange-to-tip length 0.30 m (the joint "tool_tip_joint"; change it here or with
  rcm_surgery.description.robot_description(tool_length_m=...)), shaft radius 5 mm,
  mass 0.2 kg (assumption: laparoscopic instrument with its adapter).

  <rcm_surgery_armature>: reflected rotor inertia per joint (kg m^2), read by rcm_surgery for
  both pinocchio and MuJoCo; URDF parsers ignore the element. Assumption: the order of magnitude
  of the LWR's motor inertia seen through its harmonic drives under KUKA's torque control.
-->
<robot name="lwr4plus_tool">
  <link name="lwr_base_link">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003817" ixy="0" ixz="0" iyy="0.0036" iyz="0" izz="0.003817"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a1_joint" type="revolute">
    <parent link="lwr_base_link"/>
    <child link="lwr_link_1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" velocity="1.9198622" effort="176"/>
  </joint>
  <link name="lwr_link_1">
    <inertial>
      <origin xyz="0 -0.06 0.130" rpy="0 0 0"/>
      <mass value="2.35"/>
      <inertia ixx="0.016058" ixy="0" ixz="0" iyy="0.003525" iyz="0" izz="0.013943"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.20"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a2_joint" type="revolute">
    <parent link="lwr_link_1"/>
    <child link="lwr_link_2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="1.9198622" effort="176"/>
  </joint>
  <link name="lwr_link_2">
    <inertial>
      <origin xyz="0 0.06 0.070" rpy="0 0 0"/>
      <mass value="2.35"/>
      <inertia ixx="0.016058" ixy="0" ixz="0" iyy="0.003525" iyz="0" izz="0.013943"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.20"/></geometry>
    </collision>
  </link>

  <joint name="lwr_e1_joint" type="revolute">
    <parent link="lwr_link_2"/>
    <child link="lwr_link_3"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" velocity="2.2340214" effort="100"/>
  </joint>
  <link name="lwr_link_3">
    <inertial>
      <origin xyz="0 0.06 0.130" rpy="0 0 0"/>
      <mass value="2.35"/>
      <inertia ixx="0.016058" ixy="0" ixz="0" iyy="0.003525" iyz="0" izz="0.013943"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.20"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a3_joint" type="revolute">
    <parent link="lwr_link_3"/>
    <child link="lwr_link_4"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="2.2340214" effort="100"/>
  </joint>
  <link name="lwr_link_4">
    <inertial>
      <origin xyz="0 -0.06 0.070" rpy="0 0 0"/>
      <mass value="2.35"/>
      <inertia ixx="0.016058" ixy="0" ixz="0" iyy="0.003525" iyz="0" izz="0.013943"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.20"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a4_joint" type="revolute">
    <parent link="lwr_link_4"/>
    <child link="lwr_link_5"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" velocity="3.5604717" effort="100"/>
  </joint>
  <link name="lwr_link_5">
    <inertial>
      <origin xyz="0 0 0.124" rpy="0 0 0"/>
      <mass value="2.35"/>
      <inertia ixx="0.014865" ixy="0" ixz="0" iyy="0.003525" iyz="0" izz="0.012750"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.19"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a5_joint" type="revolute">
    <parent link="lwr_link_5"/>
    <child link="lwr_link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951" upper="2.0943951" velocity="3.2114058" effort="38"/>
  </joint>
  <link name="lwr_link_6">
    <inertial>
      <origin xyz="0 0 0.0625" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.002865" ixy="0" ixz="0" iyy="0.002865" iyz="0" izz="0.002865"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
    </collision>
  </link>

  <joint name="lwr_a6_joint" type="revolute">
    <parent link="lwr_link_6"/>
    <child link="lwr_link_7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597" upper="2.9670597" velocity="3.2114058" effort="38"/>
  </joint>
  <link name="lwr_link_7">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.000417" ixy="0" ixz="0" iyy="0.000417" iyz="0" izz="0.000417"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
  </link>

  <!-- Straight laparoscopic tool: a uniform shaft from the flange to the tip. -->
  <joint name="tool_joint" type="fixed">
    <parent link="lwr_link_7"/>
    <child link="tool_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_link">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0015013" ixy="0" ixz="0" iyy="0.0015013" iyz="0" izz="0.0000025"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.30"/></geometry>
    </collision>
  </link>
  <joint name="tool_tip_joint" type="fixed">
    <parent link="tool_link"/>
    <child link="tool_tip"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
  </joint>
  <link name="tool_tip"/>

  <rcm_surgery_armature joint="lwr_a1_joint" value="0.10"/>
  <rcm_surgery_armature joint="lwr_a2_joint" value="0.10"/>
  <rcm_surgery_armature joint="lwr_e1_joint" value="0.05"/>
  <rcm_surgery_armature joint="lwr_a3_joint" value="0.05"/>
  <rcm_surgery_armature joint="lwr_a4_joint" value="0.03"/>
  <rcm_surgery_armature joint="lwr_a5_joint" value="0.015"/>
  <rcm_surgery_armature joint="lwr_a6_joint" value="0.015"/>
</robot>
