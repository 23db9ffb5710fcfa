# One sample of the measured rotor motion (published on /gr/rotor_state).
# The blade count is the length of the per-blade arrays; all of them have the same length.

# stamp: the time the sample was taken (sim time when /clock is used); frame_id: "rotor_hub".
std_msgs/Header header

# Azimuth of blade 1, psi_1, in rad, wrapped to [0, 2 pi). Blade k sits at psi_1 + 2 pi (k-1)/N.
float64 azimuth
# Rotor speed Omega in rad/s.
float64 omega

# Blade lag angle phi_k in rad, rotating frame, positive in the direction of rotation.
float64[] lag_angle
# Blade lag rate phi_k' in rad/s.
float64[] lag_rate
# Blade lag acceleration phi_k'' in rad/s^2.
float64[] lag_acceleration

# Hub (fuselage at the rotor head) displacement [x, y] in m, inertial frame.
float64[2] hub_displacement
# Hub velocity [x', y'] in m/s.
float64[2] hub_velocity
# Hub acceleration [x'', y''] in m/s^2.
float64[2] hub_acceleration
