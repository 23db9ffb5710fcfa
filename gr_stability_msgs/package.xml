<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gr_stability_msgs</name>
  <version>0.1.0</version>
  <description>Messages of the grstab ground-resonance monitoring suite: measured rotor state, simulator truth, Lyapunov spectrum, mu robustness margin, blade health; the monitor's CheckMargin service.</description>
  <maintainer email="grstab@example.com">grstab maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <!-- the packages the fields' types name (std_msgs/Header; builtin_interfaces comes with it) -->
  <depend>std_msgs</depend>
  <depend>diagnostic_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
