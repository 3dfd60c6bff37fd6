<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- properties shared by the head (metres, radians) -->
  <xacro:property name="base_height" value="0.40"/>
  <xacro:property name="pan_offset" value="0.012"/>
  <xacro:property name="tilt_height" value="0.085"/>
  <xacro:property name="tilt_limit" value="${pi/3}"/>
  <xacro:macro name="box_link" params="name size xyz:='0 0 0' colour:=grey">
    <link name="${name}">
      <visual>
        <origin xyz="${xyz}"/>
        <geometry><box size="${size}"/></geometry>
        <material name="${colour}"><color rgba="0.5 0.5 0.5 1"/></material>
      </visual>
    </link>
  </xacro:macro>
</robot>
