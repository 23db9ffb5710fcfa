<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grstab</name>
  <version>0.1.0</version>
  <description>Ground-resonance stability analysis core (pure Python, no ROS import outside grstab.ros): rotor model, Floquet, lifting, mu margin, discrete-QR Lyapunov exponents, the monitor pipeline, MCAP bags, the grstab command.</description>
  <maintainer email="grstab@example.com">grstab maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- grstab.ros (the nodes' shared helpers) and grstab.outputs.fill_message use these at run time -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>gr_stability_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The MCAP bags need the PyPI packages mcap and mcap-ros2-support, which have no rosdep key:
       pip install "mcap==1.6.0" "mcap-ros2-support==0.6.0" (README.md, "On an apt-installed ROS 2 Jazzy"). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
