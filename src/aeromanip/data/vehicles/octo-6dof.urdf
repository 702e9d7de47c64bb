<?xml version="1.0"?>
<!-- 6-DoF arm of the octo-6dof vehicle (aeromanip). Plausible servo-arm values, our choice:
     shoulder yaw / pitch, elbow pitch, wrist roll (continuous) / pitch / roll, a fixed gripper
     and the tool centre point "tcp" (end effector). theta = 0: arm stretched along +x of the
     root frame, which is the body frame moved to arm.pivot. Masses in kg, lengths in m,
     efforts in N m. -->
<robot name="octo_6dof_arm">
  <link name="arm_mount">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="6e-4" ixy="0" ixz="0" iyy="6e-4" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="arm_mount"/>
    <child link="shoulder"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="10" velocity="3"/>
  </joint>
  <link name="shoulder">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="4e-4" ixy="0" ixz="0" iyy="4e-4" iyz="0" izz="3e-4"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.571" upper="2.618" effort="10" velocity="3"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="3.75e-3" iyz="0" izz="3.75e-3"/>
    </inertial>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.618" upper="2.618" effort="8" velocity="3"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="8e-5" ixy="0" ixz="0" iyy="2.08e-3" iyz="0" izz="2.08e-3"/>
    </inertial>
  </link>
  <joint name="wrist_roll" type="continuous">
    <parent link="forearm"/>
    <child link="wrist1"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="3" velocity="6"/>
  </joint>
  <link name="wrist1">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="5e-5" ixy="0" ixz="0" iyy="8e-5" iyz="0" izz="8e-5"/>
    </inertial>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="wrist1"/>
    <child link="wrist2"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.9" effort="3" velocity="6"/>
  </joint>
  <link name="wrist2">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="5e-5" ixy="0" ixz="0" iyy="8e-5" iyz="0" izz="8e-5"/>
    </inertial>
  </link>
  <joint name="tool_roll" type="revolute">
    <parent link="wrist2"/>
    <child link="flange"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="2" velocity="6"/>
  </joint>
  <link name="flange">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="2e-5"/>
    </inertial>
  </link>
  <joint name="gripper_mount" type="fixed">
    <parent link="flange"/>
    <child link="gripper"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0.3 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="2e-4" ixy="0" ixz="0" iyy="3e-4" iyz="0" izz="1.5e-4"/>
    </inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="gripper"/>
    <child link="tcp"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
