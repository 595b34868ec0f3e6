# EMPS (Janot, Gautier, Brunot; nonlinearbenchmark.org): prismatic joint, DC motor, closed loop.
# Nominal model of issue #4: M q'' = gtau·vir − Fv q' − OF, Coulomb friction left out.
# Values: the published reference estimates (data/README.md); force = gtau·vir [N].
mechanical_1dof:
  mass: 95.1              # M [kg]
  gain: 35.15             # gtau [N/V]
  stiffness: null         # absent
  viscous: 203.5          # Fv [N s/m]
  coulomb: null           # Fc: left out on purpose
  offset: -3.16           # OF [N]
  output: position        # qm [m]
  output_gain: 1.0
  evaluation: inverse_dynamics    # closed loop: not simulated open loop
  derivative_cutoff: 15.0         # zero-phase Butterworth for q', q'' [Hz]
  calibrate: [mass, viscous, offset]
  signals: {time: t, input: vir, output: qm, external_force: pulses_N}
