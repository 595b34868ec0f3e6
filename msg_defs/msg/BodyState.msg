# Lab-scale rigid-body state of the WEC at the start of control step k.
# Order of the 6-vectors: surge, sway, heave [m]; roll, pitch, yaw [rad], about the
# equilibrium position of the centre of mass in the flume frame (z up).
std_msgs/Header header
uint64 step
float64[6] position           # true pose (the physical coupling of the proxies) [m, rad]
float64[6] velocity           # true velocity [m/s, rad/s]
float64[6] measured_position  # motion-tracking reading after moving-average and low-pass filters
float64[6] measured_velocity  # [m/s, rad/s], same filters
float64[3] fairlead_position  # true fairlead position relative to its equilibrium [m]
float64[3] fairlead_velocity  # true fairlead velocity [m/s]
float64[3] measured_fairlead_position  # fairlead marker, filtered like the body [m]
float64[3] measured_fairlead_velocity  # [m/s]
float64 wave_elevation        # undisturbed free-surface elevation at the body axis [m]
