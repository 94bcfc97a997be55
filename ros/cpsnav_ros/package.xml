<?xml version="1.0"?>
<package format="2">
  <name>cpsnav_ros</name>
  <version>0.1.0</version>
  <description>Launch files for cpsnav's ROS 1 nodes (the node code is the cpsnav Python package).</description>
  <maintainer email="cpsnav@example.org">cpsnav</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
</package>
