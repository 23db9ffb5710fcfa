<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gr_sim</name>
  <version>0.1.0</version>
  <description>Helicopter ground-resonance simulator: publishes blade lag and hub motion, with blade-hinge aging configurable live.</description>
  <maintainer email="grstab@example.com">grstab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- every import of gr_sim/ by its rosdep key (tests/test_package_deps.py checks both ways) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gr_stability_msgs</exec_depend>
  <exec_depend>grstab</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
