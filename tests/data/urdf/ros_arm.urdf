<?xml version="1.0" encoding="utf-8"?>
<!-- A small arm written the way ROS descriptions are shipped: a world link, fixed joints
     between movable ones, a prismatic joint, a joint with the default axis, a gripper with a
     mimic finger, a floating and a planar joint on side branches, and the <transmission>,
     <ros2_control> and <gazebo> blocks whose <joint> entries are not kinematic joints.
     The numbers are repeated in tests/test_urdf.py (ROS_ARM), which checks FK against them. -->
<robot name="ros_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="grey"><color rgba="0.5 0.5 0.5 1.0"/></material>
  <gazebo>
    <plugin filename="libgazebo_ros2_control.so" name="gazebo_ros2_control">
      <parameters>controllers.yaml</parameters>
    </plugin>
  </gazebo>
  <link name="world"/>
  <link name="base_link">
    <inertial><mass value="4.0"/><origin xyz="0 0 0.05"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <link name="shoulder"/>
  <link name="shoulder_mount"/>
  <link name="upper_arm"/>
  <link name="forearm"/>
  <link name="forearm_flange"/>
  <link name="wrist"/>
  <link name="tool"/>
  <link name="finger_left"/>
  <link name="finger_right"/>
  <link name="camera"/>
  <link name="cart"/>
  <link name="cart_arm"/>

  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.3"/>
  </joint>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="80" velocity="2.0"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>
  <joint name="shoulder_mount_joint" type="fixed">
    <parent link="shoulder"/>
    <child link="shoulder_mount"/>
    <origin xyz="0.05 0 0.1" rpy="1.5707963267948966 0 0"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_mount"/>
    <child link="upper_arm"/>
    <origin xyz="0 0.02 0" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 1 1"/>
    <limit lower="-1.5" upper="1.5" effort="80" velocity="1.5"/>
  </joint>
  <joint name="forearm_slide" type="prismatic">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="200" velocity="0.5"/>
  </joint>
  <joint name="forearm_flange_joint" type="fixed">
    <parent link="forearm"/>
    <child link="forearm_flange"/>
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <parent link="forearm_flange"/>
    <child link="wrist"/>
    <origin xyz="0.1 0 0" rpy="-0.4 0.5 -0.6"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="3.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="wrist"/>
    <child link="tool"/>
    <origin xyz="0 0 0.08" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="tool"/>
    <child link="finger_left"/>
    <origin xyz="0 0.01 0.02"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="tool"/>
    <child link="finger_right"/>
    <origin xyz="0 -0.01 0.02"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="camera_joint" type="floating">
    <parent link="base_link"/>
    <child link="camera"/>
    <origin xyz="0.2 0 0.5"/>
  </joint>
  <joint name="cart_joint" type="planar">
    <parent link="world"/>
    <child link="cart"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="cart_arm_joint" type="revolute">
    <parent link="cart"/>
    <child link="cart_arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>

  <transmission name="shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_pan_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <ros2_control name="ros_arm_system" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="shoulder_lift">
      <command_interface name="position"/>
      <state_interface name="position"/>
    </joint>
    <joint name="gripper_virtual_joint">
      <command_interface name="position"/>
    </joint>
  </ros2_control>
  <gazebo reference="tool">
    <material>Gazebo/Grey</material>
  </gazebo>
</robot>
