# Force controller and motor/cable proxy (Eq. 3) at the end of control step k.
std_msgs/Header header
uint64 step
float64 f_command             # force target f_tot [N]
float64 tau_in                # commanded motor torque [N m]
float64 theta                 # motor angle [rad]
float64 theta_dot             # motor speed [rad/s]
float64 f_out                 # load-cell force in the line [N]
float64 z                     # fairlead vertical displacement seen by the cable [m]
float64 tracking_error        # f_command - f_out [N]
# What a model needs to replay step k exactly (rths sysid, rths diagnose):
float64 z_rate                # rate of z over step k; z moves linearly within the step [m/s]
float64[16] tau_substeps      # torque commanded in each controller substep of step k [N m]
uint8 substeps                # entries of tau_substeps used (controller substeps; 0: none)
