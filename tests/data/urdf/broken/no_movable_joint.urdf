<?xml version="1.0"?>
<!-- Broken on purpose: every joint is fixed -->
<robot name="broken">
<link name="base"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="l2"><inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="tool"/><joint name="j1" type="fixed"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/></joint><joint name="j2" type="fixed"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/></joint><joint name="t" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/></joint>
</robot>
