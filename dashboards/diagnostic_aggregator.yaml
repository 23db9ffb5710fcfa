# diagnostic_aggregator analyzers for the grstab monitor: its statuses grouped per rotor.
#
#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file dashboards/diagnostic_aggregator.yaml
#   ros2 run rqt_robot_monitor rqt_robot_monitor      # shows /diagnostics_agg as a tree
#
# The monitor publishes one status per task on /diagnostics, named
# "<fully qualified node name>: <task>" (task: "stability", "blade N", "input"), e.g.
# "/rotor1/gr_monitor: stability" for a monitor started in the namespace /rotor1 and
# "/gr_monitor: stability" for one in the root namespace. Each GenericAnalyzer below takes one
# rotor's statuses by their prefix (find_and_remove_prefix: matches names that start with it and
# strips it from the output), so the tree reads
#
#   Aggregation / Ground resonance / rotor1 / stability, blade 1 ... blade N, input
#
# To add a rotor, copy a block and change the namespace. Monitors in any other namespace are not
# lost: "other_rotors" takes every "<namespace>/gr_monitor: <task>" not listed above it (its
# regex excludes the listed namespaces; keep the two in step) and shows them under their full
# names. The matchers are checked against the names the monitor publishes by
# tests/test_dashboards.py; see docs/dashboards.md.
analyzers:
  ros__parameters:
    path: Aggregation
    ground_resonance:
      type: diagnostic_aggregator/AnalyzerGroup
      path: Ground resonance
      analyzers:
        rotor:
          # the monitor in the root namespace (gr_monitor_node started without __ns)
          type: diagnostic_aggregator/GenericAnalyzer
          path: rotor
          find_and_remove_prefix: ['/gr_monitor: ']
          timeout: 5.0
        rotor1:
          type: diagnostic_aggregator/GenericAnalyzer
          path: rotor1
          find_and_remove_prefix: ['/rotor1/gr_monitor: ']
          timeout: 5.0
        rotor2:
          type: diagnostic_aggregator/GenericAnalyzer
          path: rotor2
          find_and_remove_prefix: ['/rotor2/gr_monitor: ']
          timeout: 5.0
        other_rotors:
          # any other namespace, nested ones too (/fleet/rotor7/gr_monitor: stability)
          type: diagnostic_aggregator/GenericAnalyzer
          path: other rotors
          regex: ['/(?!rotor1/|rotor2/)[^:]+/gr_monitor: (stability|input|blade [0-9]+)']
          timeout: 5.0
