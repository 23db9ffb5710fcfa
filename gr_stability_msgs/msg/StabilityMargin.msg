# mu robustness margin of the lifted periodic rotor model (published on /gr/stability/margin).

# stamp: stamp of the newest measured sample the nominal model was identified from.
std_msgs/Header header

# Which blade parameters are uncertain: "stiffness" or "damping".
string uncertain
# 1-based indices of the uncertain blades, one real scalar delta per blade.
uint8[] blades

# Peak over frequency of the guaranteed mu upper bound and of the lower bound (dimensionless).
float64 mu_upper
float64 mu_lower
# Guaranteed margin 1 / mu_upper: the rotor stays stable for every |delta_k| below it
# (relative deviation from the nominal; 0.083 = 8.3 %).
float64 margin
# Relative gap (mu_upper - mu_lower) / mu_upper.
float64 bound_gap
# Destabilising deviation found by the lower bound, one per uncertain blade (relative).
float64[] worst_delta
# Critical frequency in rad/s (continuous time, inverse-Tustin mapping) and angle in rad on the unit circle.
float64 critical_frequency
float64 critical_angle
# Largest characteristic-multiplier modulus of the nominal model and of the model perturbed by
# worst_delta, both by accurate Floquet integration of the original (non-lifted) model.
float64 floquet_max_multiplier_nominal
float64 floquet_max_multiplier_at_worst
# True when the Floquet check puts a multiplier on the unit circle (within tolerance) at worst_delta.
bool floquet_confirmed

# Lifting: number of sub-intervals per period and the discretisation ("zoh", "foh", "tustin").
uint32 n_h
string discretization
# Nominal the margin is computed around: rotor speed (rad/s) and identified per-blade deviations.
float64 omega
float64[] nominal_stiffness_deviation
float64[] nominal_damping_deviation
# Wall-clock time the check took, in s.
float64 compute_time
# Forecast from the identified deviations' trend when the check finished: time until this margin
# reaches 0 (s) and its 1-sigma uncertainty; both inf when the margin is not falling
# significantly, 0 when the identified rotor is already unstable. Between checks the stability
# status carries the live forecast (keys time_to_instability_s, time_to_instability_std_s).
float64 time_to_instability_s
float64 time_to_instability_std_s
