# Lab-scale force target for the actuator at control step k (predictor-corrector output).
std_msgs/Header header
uint64 step
float64[3] force              # lab-scale mooring force vector f [N]
float64 f_tot                 # magnitude |f| [N], the force the winch must apply
uint64 latest_target_step     # newest host target known when commanding (latency = step - ...)
uint8 phase                   # 0 = initial hold, 1 = predictor (extrapolating), 2 = corrector
