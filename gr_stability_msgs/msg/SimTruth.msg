# Ground truth of the simulator (published on /gr/sim/truth).
# For tests and plots only: the monitor never subscribes to it.

std_msgs/Header header

# Name of the rotor description the simulator runs ("sanches2013", "hammond1974" or a YAML file name).
string preset
# Rotor speed Omega in rad/s.
float64 omega
# Per-blade relative lag-stiffness deviation dK_k (dimensionless; 0.1 = +10 %): K_k = (1 + dK_k) K_k_nominal.
float64[] stiffness_deviation
# Per-blade relative lag-damper deviation dC_k (dimensionless; -1 = damper lost).
# For the saturated damper both C_L and chi_bar are scaled by (1 + dC_k).
float64[] damping_deviation
# Per-blade damper law: "linear" or "saturated".
string[] damper_law
# Per-blade damper slope at zero lag rate after aging, in N m s/rad (C_k for a linear damper, C_L for a saturated one).
float64[] damper_slope
