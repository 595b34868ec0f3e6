# Lock-step barrier: the clock publishes step k once every participant finished k-1.
std_msgs/Header header  # stamp = simulated lab time k * dt_con
uint64 step             # control step index k (dt_con = 0.002 s lab)
