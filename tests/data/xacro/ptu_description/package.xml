<?xml version="1.0"?>
<package format="2">
  <name>ptu_description</name>
  <version>0.1.0</version>
  <description>A small pan-tilt head written in xacro (test data of ntheo_pin).</description>
  <maintainer email="none@example.com">ntheo_pin</maintainer>
  <license>BSD-3-Clause</license>
</package>
