# Full-scale fairlead kinematics sent to the host every N control steps (Froude-scaled).
std_msgs/Header header
uint64 step                   # control step at which the sample was taken
uint64 exchange               # host exchange index j = step / N
float64[3] position           # fairlead position in the mooring frame [m, full scale]
float64[3] velocity           # [m/s, full scale]
