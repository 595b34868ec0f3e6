# A participant's report that it has published everything it owes for one step.
std_msgs/Header header
uint64 step
string node             # participant name, as listed in the clock's participants
