# rths_nodes default run: the 1:12 Sub-WEC proxy on one taut tether in a JONSWAP sea.
# ROS 2 parameter-file form; every key is required and checked (rths_nodes/config.py).
# Where each number comes from is written beside it; config/README.md has the derivations.

/**:
  ros__parameters:
    scale: 12.0                  # lambda_L, Froude length scale [-] (paper)
    rho_lab: 1000.0              # flume fresh water [kg/m^3]
    rho_full: 1025.0             # sea water [kg/m^3]
    gravity: 9.81                # [m/s^2]
    dt_con_ns: 2000000           # control step dt_con = 0.002 s [ns] (paper)
    exchange_every: 5            # N: host exchange every N control steps (paper)
    host_latency_steps: 2        # lock-step host latency [control steps]; >= N: the next
                                 # state goes out before the answer is used
    controller_substeps: 5       # actuator inner-loop substeps per control step (paper)
    seed: 1                      # waves and sensor noise [-]
    # lockstep: as fast as the machine allows, host answers used host_latency_steps after
    # the exchange (deterministic).  realtime: steps paced at dt_con of wall time, every
    # overrun recorded, host answers used when they arrive (latency measured and recorded).
    mode: lockstep
    # Body geometry every node needs, in the body frame from the waterline centre O (the
    # flume frame's origin at equilibrium, z up):
    fairlead: [0.0, 0.0, -0.6282024]  # keel centre, where the line attaches [m]
    centre_of_gravity_z: -0.50   # ballasted, well below the centre of buoyancy (-0.314 m) [m]
    # Nodes the clock's barrier waits for each step (the mooring on exchange steps only).
    participants: [wec_body, rate_transition, mooring, actuator, recorder]

clock:
  ros__parameters:
    duration: 60.0               # lab time to simulate [s]
    step_timeout: 5.0            # wall time a participant may take for one step [s]
    startup_timeout: 180.0       # wall time to wait for every participant to be ready [s];
                                 # covers compiling the kernels into an empty numba cache
                                 # (measured 10-35 s on a loaded 2-core machine)
    progress_every: 5.0          # wall time between the progress lines the launcher shows [s]
    recorder_lag_steps: 50       # steps the recorder may trail the barrier [steps]
    clock_publish_every: 5       # /clock every this many steps while anyone subscribes
                                 # (5: 100 Hz of lab time), and at the last step [steps]

wec_body:
  ros__parameters:
    # Geometry: the vertical cylinder of WEC-Sim's Capytaine example (R 0.35 m, displacement
    # 0.2417606 m^3 -> draft 0.6282 m), taken as the 1:12 Sub-WEC (full scale: R 4.2 m).
    radius: 0.35                 # [m]
    draft: 0.6282024             # [m]
    displaced_volume: 0.2417606  # [m^3] (Capytaine Hydrostatics.dat)
    # Mass leaves 230 N of net buoyancy, the tether pretension: 230 N x 0.1143 m = 26.3 N m of
    # motor torque, inside the paper's 24-28 N m pretensioned range.  m = 1000*V - 230/9.81.
    mass: 218.3151               # [kg]
    inertia: [20.0, 20.0, 13.4]  # about the centre of gravity, roll pitch yaw [kg m^2]
    # Frequency-independent radiation coefficients: Capytaine at omega = 3.88 rad/s, near the
    # moored heave natural frequency; printed by scripts/extract_hydro.py.  About the
    # waterline origin, DOF order surge sway heave roll pitch yaw.
    reference_frequency: 3.88    # [rad/s]
    added_mass:            # 6x6, row by row
      [229.786, 0.0, 0.0, 0.0, -59.2364, 0.0,
      0.0, 229.813, 0.0, 59.2405, 0.0, 0.0,
      0.0, 0.0, 76.0501, 0.0, 0.0, 0.0,
      0.0, 59.4004, 0.0, 18.8583, 0.0, 0.0,
      -59.3961, 0.0, 0.0, 0.0, 18.8577, 0.0,
      0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    radiation_damping:            # 6x6, row by row
      [303.62, 0.0, 0.0, 0.0, -72.8618, 0.0,
      0.0, 303.715, 0.0, 72.8809, 0.0, 0.0,
      0.0, 0.0, 27.4165, 0.0, 0.0, 0.0,
      0.0, 73.1301, 0.0, 17.5487, 0.0, 0.0,
      -73.1107, 0.0, 0.0, 0.0, 17.5449, 0.0,
      0.0, 0.0, 0.0, 0.0, 0.0, 5.0]
    heave_drag_coefficient: 0.5  # quadratic heave drag, flat-bottomed cylinder [-]
    # Radiation: state_space (the default since 2026-12-15) / convolution = Cummins' equation
    # with A_inf and the memory kernel K(t) = (2/pi) int B(w) cos(wt) dw from the BEM database
    # (docs/body_hydrodynamics.md); constant = A, B above at reference_frequency, as every
    # recording made before, kept for comparison.
    radiation: state_space       # state_space | convolution | constant
    hydro_database: cylinder.nc  # Capytaine NetCDF, scripts/hydro_database.py (6 DOF, A_inf)
    radiation_kernel_length: 10.0  # K(t) kept up to this lag [s] (|K| < 0.15 % of its peak)
    radiation_fit_tolerance: 0.01  # state space: normalised RMS kernel error per entry,
                                 # and the passivity margin allowed [-]
    viscous:                     # WEC-Sim's viscDrag and linearDamping, per DOF surge..yaw
      drag_coefficient: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # C_d [-] (heave's flat bottom: above)
      characteristic_area: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # A [m^2; m^5 for rotations]
      linear_damping:              # 6x6, row by row [N s/m, N s, N m s]
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      relative_velocity: false   # drag on body velocity minus the undisturbed flow's
      flow_depth: -0.3141        # where the flow velocity is taken: centre of buoyancy [m]
    excitation_file: cylinder_excitation.csv  # Capytaine excitation per unit amplitude
    waves:
      # jonswap | pierson_moskowitz (IEC TS 62600-2, from Hs and Tp) | regular (H = Hs, T = Tp)
      # | elevation_file (a record t [s], eta [m], WEC-Sim's etaImport) | calm
      spectrum: jonswap
      discretisation: equal_spacing  # equal_spacing (jittered in each bin) | equal_energy
      scale: lab                 # lab | full: every wave number below is full scale (Froude)
      elevation_file: ''         # CSV with columns time, elevation; absolute or in config/
      significant_height: 0.0833 # Hs [m] (1.0 m full scale; at 2 m this body pitches > 30 deg)
      peak_period: 2.309         # Tp [s] (8.0 s full scale)
      gamma: 3.3                 # JONSWAP peak enhancement [-]
      components: 200            # [-], random phases (seed), spaced as discretisation says
      min_frequency: 1.0         # [rad/s] (full scale if scale: full)
      max_frequency: 10.0        # [rad/s]
      ramp_time: 5.0             # cosine ramp of the wave excitation [s]
    sensor:
      position_noise: 0.0002     # motion tracking, 1 sigma [m]
      angle_noise: 0.0005        # [rad]
      velocity_noise: 0.002      # [m/s]
      angular_velocity_noise: 0.005  # [rad/s]
      moving_average_window: 3   # samples of dt_con [-]
      lowpass_cutoff: 20.0       # first-order low-pass [Hz]
    initial_heave: 0.0           # heave offset at t = 0 (decay tests) [m]

rate_transition:
  ros__parameters:
    predictor_order: 2           # Lagrange order of the predictor-corrector (1-3)
    motion_lead: 0.0             # extrapolate the tracked fairlead motion sent to the host this
                                 # far ahead, against the tracker's delay (~0.010 s) [s]
    # Real time, when the host's answer has not arrived host_latency_steps after its exchange:
    # predict: keep extrapolating (OpenFresco's default); hold: repeat the last command until
    # it arrives; wait: do not command the step until it arrives (the loop slows down, the
    # clock records the overruns).  Every late step is counted in the run's timing event.
    late_host: predict

mooring:
  ros__parameters:
    input_file: tether.moordyn.txt   # MoorDyn input, relative to this file's directory
    fail_on_tension: 4.0e6       # stop the run if the fairlead tension exceeds this [N, full]
    added_delay: 0.0             # extra wall time per exchange, to rehearse a slow host [s]

actuator:
  ros__parameters:
    motor:                       # Eq. 3, Table 1 of the paper
      inertia: 0.0403            # I [kg m^2]
      viscous_damping: 20.033    # b [N m s/rad]
      coulomb_friction: 0.401    # tau_c [N m]
      cable_stiffness: 369282.43 # k_cable [N/m]
      motor_stiffness: 0.974     # k_motor [N/rad]
      pulley_radius: 0.1143      # r [m]
    controller:
      feedback_gain: 2.0         # proportional force feedback, torque = r * gain * error [-]
      integral_gain: 20.0        # integral force feedback [1/s]
      friction_compensation: true    # feed-forward of b*theta_dot_ref + tau_c*sgn(...)
      velocity_feedforward: true     # reel the line at the rate the fairlead moves
      velocity_lead: 0.0         # extrapolate the tracked fairlead velocity this far ahead,
                                 # against the tracker's delay (~0.010 s) [s]
      model_feedforward: false   # feed-forward through the whole model: + I*theta_ddot_ref,
                                 # the model's friction mechanisms, its load-cell offset and
                                 # time delay (rths_nodes/actuator.py) [-]
      feedforward_model: plant   # plant: the model is motor.* and mechanisms.* (the actuator
                                 # itself); given: feedforward.motor.* (default motor.*) and
                                 # feedforward.mechanisms.*, e.g. rths diagnose's feedforward.yaml
    limits:
      load_cell_rating: 4000.0   # Sensing Systems submersible load cell [N] (paper)
      torque_limit: 150.0        # winch motor peak torque (assumed; the paper gives none) [N m]
      tracking_error: 60.0       # |f_command - f_out| that trips the interlock [N]
      tracking_error_steps: 25   # ... when it persists this many control steps [steps]
    pulley_position: [0.0, 0.0, -4.6]  # floor pulley below the body (flume 4.6 m deep), flume frame [m]
    load_cell_noise: 0.27        # 1 sigma load-cell noise [N] (the paper's ramp-fit RMSE)

recorder:
  ros__parameters:
    output: ''                   # MCAP path; '' = ./rths_run.mcap (the launcher sets --out)
    run_config: ''               # merged parameter file of the whole run, kept in the MCAP
                                 # metadata (the launcher sets it); '' = the recorder's own
    chunk_size: 65536            # MCAP chunk size [bytes]; a killed run loses at most one (~0.2 s)
