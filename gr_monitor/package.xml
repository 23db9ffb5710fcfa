<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gr_monitor</name>
  <version>0.1.0</version>
  <description>Online ground-resonance stability monitor (sliding-window Lyapunov exponents, periodic mu margin of the lifted model, blade health), bag recorder and player.</description>
  <maintainer email="grstab@example.com">grstab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- every import of gr_monitor/ and of its launch files by its rosdep key, and what the launch files
       start (tests/test_package_deps.py checks both ways) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gr_stability_msgs</exec_depend>
  <exec_depend>grstab</exec_depend>
  <!-- launch/grstab.launch.py (launch, launch_ros; ament_index_python to look for diagnostic_aggregator),
       launch/grstab.launch.xml (the XML front-end), and the simulator they start -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>gr_sim</exec_depend>
  <!-- Not declared: diagnostic_aggregator, which only aggregator:=true starts (without it that option
       refuses in one line: apt install ros-jazzy-diagnostic-aggregator); and foxglove-sdk, the PyPI
       package of gr_foxglove_bridge, which has no rosdep key (README.md's pip step, docs/dashboards.md). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
