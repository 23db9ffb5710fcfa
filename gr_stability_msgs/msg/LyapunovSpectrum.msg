# Sliding-window Lyapunov characteristic exponents of the measured motion (published on /gr/stability/lce).

# stamp: stamp of the newest rotor-state sample inside the window.
std_msgs/Header header

# Exponents in 1/s, in descending order, after pair averaging (near-equal pairs replaced by their mean).
float64[] exponents
# The same exponents before pair averaging, in 1/s, descending.
float64[] raw_exponents
# For each exponent, the 0-based index of the exponent it was averaged with, or -1 when unpaired.
int32[] paired_with

# Length of the window the estimate covers, in s.
float64 window_s
# Number of QR steps (samples) in the window.
uint32 sample_count
# True when the window is full and the largest exponent changed by less than the tolerance
# over the last quarter of the window.
bool converged
# Change of the largest exponent over the last quarter of the window, in 1/s.
float64 convergence_change
# Reading of the spectrum: "stable" (all exponents clearly negative), "limit_cycle" (largest
# within the tolerance of zero), "unstable" (largest clearly positive) or "unknown" (not converged).
string regime
