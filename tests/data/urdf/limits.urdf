<?xml version="1.0"?>
<!-- Joints that keep what they have: a continuous joint (its lower/upper are ignored, as URDF
     says), a <limit> with only effort and velocity, a lower limit without an upper one, a joint
     without a velocity limit, and one without a <limit> at all. -->
<robot name="limits">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="l5"/>
  <link name="tip"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="4"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3" rpy="0 0.3 0"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="2"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.25 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" effort="5" velocity="1"/>
  </joint>
  <joint name="roll" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1"/>
  </joint>
  <joint name="free" type="revolute">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="l5"/><child link="tip"/>
    <origin xyz="0.05 0 0"/>
  </joint>
</robot>
