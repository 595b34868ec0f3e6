# Wrench of the actuator line on the body about its centre of mass, held over step k+1.
std_msgs/Header header
uint64 step
float64[6] wrench             # Fx, Fy, Fz [N]; Mx, My, Mz [N m]
