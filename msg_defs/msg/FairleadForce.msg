# Full-scale mooring force on the body at the fairlead, computed by MoorDyn for one exchange.
std_msgs/Header header
uint64 step                   # control step of the fairlead state this answers
uint64 exchange
float64[3] force              # force of the line on the body [N, full scale]
float64 tension               # fairlead tension |force| [N, full scale]
