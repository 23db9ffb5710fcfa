<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grstab</name>
  <version>0.1.0</version>
  <description>Ground-resonance stability analysis core (pure Python, no ROS import outside grstab.ros): rotor model, Floquet, lifting, mu margin, discrete-QR Lyapunov exponents, the monitor pipeline, MCAP bags, the grstab command.</description>
  <maintainer email="grstab@example.com">grstab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import of grstab/ by its rosdep key (tests/test_package_deps.py checks both ways; the keys
       were looked up in ros/rosdistro, tests/rosdep_keys.txt). grstab.ros (the nodes' helpers) and
       grstab.bag.schemas use rclpy, rcl_interfaces and ament_index_python; the message packages are
       those of the topic and service tables (grstab.outputs.TOPICS, SERVICES), whose types grstab.ros.topics
       imports by name. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>gr_stability_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- a pip key of rosdep/python.yaml (rosdep installs it with pip, which brings mcap, lz4 and zstandard) -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep key exists for mcap (the bags), dask and distributed (grstab fleet, sweeps with
       scheduler) or pyarrow (fleet trend tables): README.md, "On an apt-installed ROS 2 Jazzy", installs
       them with pip at the versions of requirements.lock. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
