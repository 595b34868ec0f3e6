# Motor/cable proxy parameters (Eq. 3), Table 1 of the paper: the nominal actuator model.
# Layer this file over config/default.yaml (or pass an identified one from `rths sysid fit`).
actuator:
  ros__parameters:
    motor:
      inertia: 0.0403             # I, motor rotor (datasheet) + drum (CAD) [kg m^2]
      viscous_damping: 20.033     # b [N m s/rad]
      coulomb_friction: 0.401     # tau_c [N m]
      cable_stiffness: 369282.43  # k_cable, effective dynamic stiffness of the line [N/m]
      motor_stiffness: 0.974      # k_motor [N/rad], as printed in Table 1
      pulley_radius: 0.1143       # r [m] (Table 1; the text mentions a 0.3 m diameter pulley)
