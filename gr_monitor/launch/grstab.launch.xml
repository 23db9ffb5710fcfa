<!--
  Launch the ground-resonance monitor and, by launch arguments, the simulator, a bag recorder, the
  Foxglove bridge and diagnostic_aggregator: grstab.launch.py, included, so the graph, the
  arguments (what ros2 launch's show-args option prints for this file) and their precedence are
  the same by construction (docs/launch.md). Every argument given here reaches it:

    ros2 launch gr_monitor grstab.launch.xml namespace:=rotor1 record:=true

  The XML front-end cannot leave a parameter out when its argument is empty (a <param> takes no
  if/unless; <set_parameter> sets global parameters, which Jazzy's launch_ros shares with the
  nodes of a file that includes this one), hence the one definition, in Python.
-->
<launch>
  <include file="$(find-pkg-share gr_monitor)/launch/grstab.launch.py"/>
</launch>
