# diagnostic_aggregator analyzers for the grstab monitor: every monitor's statuses, whatever its
# namespace, under Aggregation / Ground resonance (installed as share/gr_monitor/config/; also at
# dashboards/diagnostic_aggregator.yaml in the repository).
#
#   ros2 launch gr_monitor grstab.launch.py aggregator:=true      # starts aggregator_node with this file
#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file diagnostic_aggregator.yaml
#   ros2 run rqt_robot_monitor rqt_robot_monitor                  # shows /diagnostics_agg as a tree
#
# The monitor publishes one status per task on /diagnostics, named "<fully qualified node name>:
# <task>" (task: "stability", "blade N", "landing gear", "input"): "/rotor1/gr_monitor: stability" in the namespace
# /rotor1, "/gr_monitor: stability" in the root one. What the GenericAnalyzer does with it (Jazzy,
# diagnostic_aggregator generic_analyzer.cpp, status_item.hpp):
# - contains: takes every status whose name contains one of the strings: "/gr_monitor: " is the
#   end of a monitor's node name in any namespace (not "/my_gr_monitor: ", not "/gr_sim: ");
# - the output name is path + "/" + the status name with every "/" turned into a space
#   ("... Ground resonance/ rotor1 gr_monitor: stability");
# - remove_prefix: strips a prefix from that name; "/" (compared as " ") leaves the leading space
#   out, so the tree reads
#
#     Aggregation / Ground resonance / rotor1 gr_monitor: stability, rotor1 gr_monitor: blade 1 ...
#                                      rotor2 gr_monitor: stability ...  (gr_monitor: ... in the root)
#
# No rotor is named here, so a new namespace needs no edit. (startswith and find_and_remove_prefix
# match the start of the name, i.e. one namespace each: what a per-rotor group would need.) A
# monitor renamed with __node goes to the aggregator's "Other" group. The matchers are checked
# against the names the monitor publishes by tests/test_dashboards.py; see docs/dashboards.md.
analyzers:
  ros__parameters:
    path: Aggregation
    ground_resonance:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Ground resonance
      contains: ['/gr_monitor: ']
      remove_prefix: ['/']
      timeout: 5.0
