# Blade hinge properties identified online from the measured motion (published on /gr/blade_health).

# stamp: stamp of the newest sample used.
std_msgs/Header header

# Per-blade relative lag-stiffness deviation dK_k from nominal (dimensionless) and its 1-sigma uncertainty.
float64[] stiffness_deviation
float64[] stiffness_deviation_std
# Per-blade relative lag-damper deviation dC_k from nominal (dimensionless; -1 = damper lost) and its 1-sigma uncertainty.
# For a saturated damper this is the relative deviation of its zero-rate slope C_L.
float64[] damping_deviation
float64[] damping_deviation_std

# Length of the identification window in s and the number of samples in it.
float64 window_s
uint32 sample_count
# 1-based index of the blade whose identified deviation is largest relative to its uncertainty (0: none stands out).
uint8 worst_blade
