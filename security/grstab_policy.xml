<?xml version="1.0" encoding="UTF-8"?>
<!--
  grstab: SROS2 access-control policy of the node suite (docs/security.md).

  One enclave per node, named /grstab/<node>. Topic and service names are relative to the profile's
  namespace ("/": the nodes as started by make demo and the README; a fleet that starts them in
  /rotor1 ... needs profiles with ns="/rotor1" and so on). Only what each node needs is allowed;
  everything else is denied by default. In particular only gr_sim and gr_player (replaying a bag) may
  publish gr/rotor_state, and only gr_monitor may publish the stability results and /diagnostics.

  On a ROS 2 Jazzy install whose Fast DDS is built with security (the Debian/RoboStack packages; the
  PyPI wheels of this checkout are not):
      ros2 security create_keystore ~/grstab_keystore
      ros2 security generate_artifacts -k ~/grstab_keystore -p security/grstab_policy.xml
  (an enclave each, with its permissions from this policy).
  then run each node with ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce
  ROS_SECURITY_KEYSTORE=~/grstab_keystore and the ROS argument enclave /grstab/<node>
  (the exact command lines are in docs/security.md).

  Every profile also carries what any rclpy node uses: /rosout, /parameter_events and its own
  parameter and type-description services (what sros2's common/node.xml includes).
-->
<policy version="0.2.0">
  <enclaves>

    <!-- the simulator: publishes the measured rotor motion, the truth and (in sim time) the clock -->
    <enclave path="/grstab/gr_sim">
      <profiles>
        <profile ns="/" node="gr_sim">
          <topics publish="ALLOW">
            <topic>gr/rotor_state</topic>
            <topic>gr/sim/truth</topic>
            <topic>clock</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>

    <!-- the monitor: reads the rotor state (and /clock with use_sim_time), publishes its results -->
    <enclave path="/grstab/gr_monitor">
      <profiles>
        <profile ns="/" node="gr_monitor">
          <topics subscribe="ALLOW">
            <topic>gr/rotor_state</topic>
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>gr/stability/lce</topic>
            <topic>gr/stability/margin</topic>
            <topic>gr/blade_health</topic>
            <topic>diagnostics</topic>
            <topic>gr/monitor/diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>

    <!-- the recorder: subscribes every recorded topic (grstab.outputs.RECORDED_TOPICS), publishes nothing of the suite -->
    <enclave path="/grstab/gr_recorder">
      <profiles>
        <profile ns="/" node="gr_recorder">
          <topics subscribe="ALLOW">
            <topic>gr/rotor_state</topic>
            <topic>gr/sim/truth</topic>
            <topic>gr/stability/lce</topic>
            <topic>gr/stability/margin</topic>
            <topic>gr/blade_health</topic>
            <topic>diagnostics</topic>
            <topic>clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>

    <!-- the player: republishes a bag's rotor state (and /clock); add its other topics if it plays them -->
    <enclave path="/grstab/gr_player">
      <profiles>
        <profile ns="/" node="gr_player">
          <topics publish="ALLOW">
            <topic>gr/rotor_state</topic>
            <topic>gr/sim/truth</topic>
            <topic>clock</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>

    <!-- an operator's tool (ros2 param set, a dashboard): reads the results, changes parameters -->
    <enclave path="/grstab/operator">
      <profiles>
        <profile ns="/" node="grstab_operator">
          <topics subscribe="ALLOW">
            <topic>gr/stability/lce</topic>
            <topic>gr/stability/margin</topic>
            <topic>gr/blade_health</topic>
            <topic>diagnostics</topic>
            <topic>gr/monitor/diagnostics</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services request="ALLOW">
            <service>gr_sim/get_parameters</service>
            <service>gr_sim/set_parameters</service>
            <service>gr_sim/list_parameters</service>
            <service>gr_sim/describe_parameters</service>
            <service>gr_monitor/get_parameters</service>
            <service>gr_monitor/set_parameters</service>
            <service>gr_monitor/list_parameters</service>
            <service>gr_monitor/describe_parameters</service>
          </services>
        </profile>
      </profiles>
    </enclave>

  </enclaves>
</policy>
