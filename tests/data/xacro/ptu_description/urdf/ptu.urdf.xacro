<?xml version="1.0"?>
<robot name="ptu" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="common.xacro"/>
  <xacro:include filename="$(find ptu_parts)/urdf/camera.xacro"/>

  <xacro:box_link name="base_link" size="0.2 0.2 ${base_height}" xyz="0 0 ${base_height/2}"/>
  <xacro:box_link name="pan_link" size="0.08 0.08 0.06"/>
  <xacro:box_link name="tilt_link" size="0.05 0.1 0.05"/>

  <joint name="pan" type="revolute">
    <parent link="base_link"/>
    <child link="pan_link"/>
    <origin xyz="0 0 ${base_height}"/>
    <axis xyz="0 0 1"/>
    <limit lower="${-pi}" upper="${pi}" effort="1" velocity="1"/>
  </joint>
  <joint name="tilt" type="revolute">
    <parent link="pan_link"/>
    <child link="tilt_link"/>
    <origin xyz="${pan_offset} 0 ${tilt_height}" rpy="0.01 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="${-tilt_limit}" upper="${tilt_limit}" effort="1" velocity="1"/>
  </joint>

  <xacro:ptu_camera parent="tilt_link" name="cam" xyz="0.03 0.004 0.02"/>
</robot>
