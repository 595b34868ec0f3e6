# The compensated hybrid loop (docs/fidelity_study.md): layer it over config/default.yaml.
#   scripts/rths_launch.sh --config config/default.yaml --config config/compensated.yaml
# On the default case (20 s, seed 1) it takes the run against the reference solution from
# heave J2 15.5 % / tension J2 17.0 % to 0.6 % / 2.7 %, and force tracking (true line force
# against the command) from J2 9.9 % to 2.9 %.
rate_transition:
  ros__parameters:
    motion_lead: 0.010           # the motion tracker's delay, led over in what the host sees [s]
actuator:
  ros__parameters:
    controller:
      feedback_gain: 8.0         # four times the default proportional gain [-]
      integral_gain: 160.0       # integral action that still has gain at wave frequency [1/s]
      velocity_lead: 0.010       # the tracker's delay, led over in the reeling feed-forward [s]
