# Something a run must remember: a safe stop, a fault, an overrun.
std_msgs/Header header
uint64 step
string node
string kind                   # 'safe_stop', 'fault', 'overrun', 'info'
string reason
