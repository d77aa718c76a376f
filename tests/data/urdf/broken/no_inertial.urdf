<?xml version="1.0"?>
<!-- Broken on purpose: no link has an <inertial> (ROS-Industrial style) -->
<robot name="broken">
<link name="base"/><link name="l1"/><link name="l2"/><link name="tool"/><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint><joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint><joint name="t" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/></joint>
</robot>
