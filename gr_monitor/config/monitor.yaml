# gr_monitor_node: every parameter at its default (docs/gr_monitor.md#parameters has the meaning of each).
# Copy and edit, then: ros2 launch gr_monitor grstab.launch.py params_file:=/path/to/monitor.yaml
# '/**' applies to the node in any namespace and under any name.
/**:
  ros__parameters:
    preset: sanches2013
    damper_law: ''
    cl_ratio: 1.0
    hardware_id: ''
    margin_timeout_s: 120.0
    sample_rate_hz: 1000.0
    window_s: 10.0
    lce_exponents: 4
    lce_method: cn
    lce_coordinates: si
    lce_decimation: 2
    lce_pair_tol: 0.02
    lce_zero_tol: 0.02
    lce_convergence_tol: 0.01
    lce_rate_hz: 10.0
    id_window_s: 10.0
    id_prior_std: 1.0
    id_instrument_delay: 5
    id_model_sigma: 3.0
    margin_period_s: 10.0
    n_h: 30
    discretization: foh
    gap_s: 0.05
    omega_min_fraction: 0.2
    omega_max_fraction: 2.0
    reset_after_samples: 200
    margin_warn: 0.05
    margin_error: 0.02
    lce_warn: 0.05
    lce_error: 0.05
    blade_deviation_warn: 0.1
    blade_deviation_error: 0.5
    blade_sigma: 3.0
    stale_timeout_s: 2.0
    input_hold_s: 10.0
