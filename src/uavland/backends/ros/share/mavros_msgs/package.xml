<?xml version="1.0"?>
<!-- The part of MAVROS's mavros_msgs (mavlink/mavros, ROS 1) that the ROS plug uses: State,
     PositionTarget, SetMode, CommandBool, their definition files copied verbatim (docs/spec.md,
     section 3). Debian does not package mavros_msgs; with this folder on ROS_PACKAGE_PATH and the
     modules `uavland ros env` generates on PYTHONPATH, ROS's own tools (rostopic, rosservice, rosmsg)
     find the types. MAVROS's definitions are licensed GPLv3, LGPLv3 or BSD; BSD is taken here. -->
<package format="2">
  <name>mavros_msgs</name>
  <version>0.1.0</version>
  <description>MAVROS's State, PositionTarget, SetMode and CommandBool, as shipped by uavland</description>
  <maintainer email="maintainer@example.invalid">uavland</maintainer>
  <license>BSD</license>
  <url type="repository">https://github.com/mavlink/mavros</url>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
