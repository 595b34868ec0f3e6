# Full-scale mooring force on the body at the fairlead, computed by MoorDyn.
# The answer to exchange j is the force at the END of integration step j, i.e. the target
# for control step target_step = (j + 1) * N.  The force at initialisation (before any
# integration step) is sent once with target_step = 0.
std_msgs/Header header
uint64 step                   # control step of the fairlead state this answers
uint64 exchange               # j
uint64 target_step            # control step at which this force is the target
float64[3] force              # force of the line on the body [N, full scale]
float64 tension               # fairlead tension |force| [N, full scale]
