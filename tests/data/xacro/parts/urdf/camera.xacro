<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- a camera with a REP 103 optical frame and a two-finger shutter whose second blade mimics the first -->
  <xacro:macro name="ptu_camera" params="parent name xyz">
    <link name="${name}_link">
      <visual>
        <geometry><mesh filename="package://ptu_parts/meshes/camera.stl" scale="0.001 0.001 0.001"/></geometry>
      </visual>
    </link>
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}_link"/>
      <origin xyz="${xyz}"/>
    </joint>
    <link name="${name}_optical_frame"/>
    <joint name="${name}_optical_joint" type="fixed">
      <parent link="${name}_link"/>
      <child link="${name}_optical_frame"/>
      <origin rpy="${-pi/2} 0 ${-pi/2}"/>
    </joint>
    <xacro:property name="blade_travel" value="0.6"/>
    <link name="${name}_blade_a"/>
    <link name="${name}_blade_b"/>
    <joint name="${name}_blade_a_joint" type="revolute">
      <parent link="${name}_link"/>
      <child link="${name}_blade_a"/>
      <axis xyz="1 0 0"/>
      <limit lower="0" upper="${blade_travel}" effort="1" velocity="1"/>
    </joint>
    <joint name="${name}_blade_b_joint" type="revolute">
      <parent link="${name}_link"/>
      <child link="${name}_blade_b"/>
      <axis xyz="1 0 0"/>
      <limit lower="${-blade_travel}" upper="0" effort="1" velocity="1"/>
      <mimic joint="${name}_blade_a_joint" multiplier="-1" offset="0"/>
    </joint>
  </xacro:macro>
</robot>
