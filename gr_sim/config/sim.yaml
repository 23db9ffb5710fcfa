# gr_sim_node: every parameter at its default (docs/gr_sim.md#parameters has the meaning of each).
# Copy and edit, then: ros2 launch gr_monitor grstab.launch.py sim_params_file:=/path/to/sim.yaml
# '/**' applies to the node in any namespace and under any name.
/**:
  ros__parameters:
    preset: sanches2013
    omega_rad_s: 0.0
    runup_omega_end_rad_s: 0.0
    runup_start_s: 0.0
    runup_duration_s: 0.0
    damper_law: ''
    cl_ratio: 1.0
    stiffness_aging:
    - const:0
    damping_aging:
    - const:0
    force_std_n: 200.0
    force_cutoff_hz: 20.0
    kick_amplitude_n: 0.0
    kick_period_s: 5.0
    kick_duration_s: 0.02
    kick_direction_rad: 0.7853981633974483
    noise_hub_displacement_m: 1.0e-06
    noise_lag_angle_rad: 1.0e-05
    noise_hub_velocity_m_s: 1.0e-05
    noise_lag_rate_rad_s: 0.0001
    noise_hub_acceleration_m_s2: 0.001
    noise_lag_acceleration_rad_s2: 0.01
    initial_lag_rad: 0.01
    seed: 0
    duration_s: 0.0
    rate_hz: 1000.0
    truth_rate_hz: 10.0
    substeps: 1
    real_time: true
    wait_for_subscribers: 0
    time_scale: 0.0
