<!--
  Launch the ground-resonance monitor and, by launch arguments, the simulator and a bag recorder:
  the same graph as grstab.launch.py (see there).

    ros2 launch gr_monitor grstab.launch.xml namespace:=rotor1 record:=true
-->
<launch>
  <arg name="namespace" default="" description="Namespace of every node (e.g. rotor1); empty = the root namespace"/>
  <arg name="preset" default="sanches2013" description="Rotor description of simulator and monitor: a preset name or a YAML file"/>
  <arg name="use_sim_time" default="false" description="true: every node on /clock, the simulator in sim time (publishing it)"/>
  <arg name="sim" default="true" description="Start the simulator (gr_sim_node)"/>
  <arg name="record" default="false" description="Record the suite topics into an MCAP bag (gr_recorder_node)"/>
  <arg name="params_file" default="$(find-pkg-share gr_monitor)/config/monitor.yaml" description="Parameters of the monitor (a ROS 2 params file)"/>
  <arg name="sim_params_file" default="$(find-pkg-share gr_sim)/config/sim.yaml" description="Parameters of the simulator (a ROS 2 params file)"/>
  <arg name="output_dir" default="." description="Recorder: directory in which the bag is created"/>
  <arg name="bag_name" default="" description="Recorder: bag directory name; empty = grstab_&lt;date&gt;-&lt;time&gt;"/>

  <node pkg="gr_monitor" exec="gr_monitor_node" name="gr_monitor" namespace="$(var namespace)" output="screen">
    <param from="$(var params_file)"/>
    <param name="preset" value="$(var preset)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
  <node pkg="gr_sim" exec="gr_sim_node" name="gr_sim" namespace="$(var namespace)" output="screen" if="$(var sim)">
    <param from="$(var sim_params_file)"/>
    <param name="preset" value="$(var preset)"/>
    <param name="real_time" value="$(not $(var use_sim_time))"/>
  </node>
  <node pkg="gr_monitor" exec="gr_recorder_node" name="gr_recorder" namespace="$(var namespace)" output="screen" if="$(var record)">
    <param name="output_dir" value="$(var output_dir)"/>
    <param name="bag_name" value="$(var bag_name)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
