rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 21001436019
  starting_time:
    nanoseconds_since_epoch: 1797308478446490979
  message_count: 36047
  topics_with_message_count:
  - topic_metadata:
      name: /gr/stability/lce
      type: gr_stability_msgs/msg/LyapunovSpectrum
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_31a1ae6c39c1acd265510e132f84bed84d43098364f36b1a822c0dc280faad76
    message_count: 349
  - topic_metadata:
      name: /gr/stability/margin
      type: gr_stability_msgs/msg/StabilityMargin
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_775986a5cea44baa1e3e28427222c51b3fce427763a9504b7023dd86ee77a71a
    message_count: 12
  - topic_metadata:
      name: /gr/blade_health
      type: gr_stability_msgs/msg/BladeHealth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_3e22a4cb8c322ccb43fe3fae36ae5132bd78de400efa70e0c0343ed8f51dc4a2
    message_count: 350
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
    message_count: 22
  - topic_metadata:
      name: /gr/rotor_state
      type: gr_stability_msgs/msg/RotorState
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b931c61e6f64fa0de41543145c3ffcf30eee22f029763bcbb16185583329ea0c
    message_count: 35000
  - topic_metadata:
      name: /gr/sim/truth
      type: gr_stability_msgs/msg/SimTruth
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6fd676bcbbf603ce2ffe8433eedb14577ca07c29a7e1908a63aad8aa979e3763
    message_count: 314
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - damper_failure_0.mcap
  files:
  - path: damper_failure_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797308478446490979
    duration:
      nanoseconds: 21001436019
    message_count: 36047
  custom_data: null
  ros_distro: jazzy
