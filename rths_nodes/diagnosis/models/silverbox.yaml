# Silverbox benchmark (Wigren & Schoukens; nonlinearbenchmark.org; data/README.md): an
# electronic mass-spring-damper m y'' + d y' + k(y) y = u with a hardening spring
# k(y) = a + b y^2.  Nominal: the LINEAR model (b left out), mass normalised to 1, values from
# a second-order ARX fit of one multisine period, re-calibrated by the diagnosis.  q = y/0.01
# (output_gain 0.01), so that a cubic term k3 q^3 is of order one in these units.
mechanical_1dof:
  mass: 1.0               # normalisation [V s^2 per unit q, "N" = V]
  gain: 1.72e7            # input gain [unit q s^-2 per V]
  stiffness: 1.905e5      # linear stiffness a (69.5 Hz with mass 1) [s^-2]
  viscous: 41.5           # damping d [s^-1]
  coulomb: null
  offset: 0.0             # constant force: the input's offset error on V1
  output: position        # V2 [V] = output_gain * q
  output_gain: 0.01
  evaluation: simulation  # open loop from rest (each block starts after a zero-input stretch)
  input_hold: foh
  calibrate: [gain, stiffness, viscous, offset]
  signals: {time: t, input: V1, output: V2}
