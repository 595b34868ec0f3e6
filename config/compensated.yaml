# The compensated hybrid loop (docs/fidelity_study.md): layer it over config/default.yaml.
#   scripts/rths_launch.sh --config config/default.yaml --config config/compensated.yaml
# On the default case (20 s, seed 1) it takes the run against the reference solution from
# heave J2 15.5 % / tension J2 17.1 % to 0.7 % / 1.7 %, and force tracking (true line force
# against the command) from J2 8.8 % to 2.6 % (1.9 % without the load cell's noise).
wec_body:
  ros__parameters:
    sensor:
      lowpass_cutoff: 8.0        # the tracker's low-pass, lowered from 20 Hz: less of its
                                 # noise reaches the reeling, its delay is led over below [Hz]
rate_transition:
  ros__parameters:
    motion_lead: 0.020           # the motion tracker's delay (2 ms moving average + 1/(2 pi
                                 # 8 Hz)), led over in what the host sees [s]
actuator:
  ros__parameters:
    controller:
      feedback_gain: 8.0         # four times the default proportional gain [-]
      integral_gain: 160.0       # integral action that still has gain at wave frequency [1/s]
      velocity_lead: 0.020       # the tracker's delay, led over in the reeling feed-forward [s]
