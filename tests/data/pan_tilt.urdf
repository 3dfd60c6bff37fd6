<?xml version="1.0"?>
<!-- Hand-written test robot (not made by ntheo_pin): a mobile base with a prismatic
     torso lift, a small arm joint on a side branch, and a pan-tilt head whose axes are
     offset from each other, mounted with non-zero rpy origins, carrying a camera.
     Lengths in metres.  Camera conventions: camera_link +x forward (REP 103),
     camera_optical_frame +z forward (REP 103 optical frame). -->
<robot name="pan_tilt_head">
  <link name="base_link">
    <visual name="base_box">
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><box size="0.5 0.4 0.2"/></geometry>
    </visual>
  </link>
  <link name="torso">
    <visual name="torso_cylinder">
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.6"/></geometry>
    </visual>
  </link>
  <link name="neck"/>
  <link name="head_pan_link">
    <visual name="pan_box">
      <origin xyz="0.02 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.08 0.1 0.06"/></geometry>
    </visual>
  </link>
  <link name="head_tilt_link">
    <visual name="head_box">
      <origin xyz="0.05 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.12 0.16 0.08"/></geometry>
    </visual>
  </link>
  <link name="camera_link"/>
  <link name="camera_optical_frame"/>
  <link name="arm_link"/>

  <joint name="torso_lift" type="prismatic">
    <parent link="base_link"/>
    <child link="torso"/>
    <origin xyz="0.05 -0.02 0.25" rpy="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.3" effort="100" velocity="0.1"/>
  </joint>
  <joint name="neck_mount" type="fixed">
    <parent link="torso"/>
    <child link="neck"/>
    <origin xyz="0.03 0.01 0.62" rpy="0.04 -0.06 0.3"/>
  </joint>
  <joint name="head_pan" type="revolute">
    <parent link="neck"/>
    <child link="head_pan_link"/>
    <origin xyz="0.015 -0.01 0.05" rpy="0.02 0.03 -0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="5" velocity="2"/>
  </joint>
  <joint name="head_tilt" type="revolute">
    <parent link="head_pan_link"/>
    <child link="head_tilt_link"/>
    <origin xyz="0.04 0.012 0.065" rpy="0.05 -0.02 0.03"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="1.2" effort="5" velocity="2"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="head_tilt_link"/>
    <child link="camera_link"/>
    <origin xyz="0.09 0.03 0.025" rpy="-0.03 0.04 0.02"/>
  </joint>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <joint name="arm_joint" type="revolute">
    <parent link="torso"/>
    <child link="arm_link"/>
    <origin xyz="0.1 0.2 0.4" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
</robot>
