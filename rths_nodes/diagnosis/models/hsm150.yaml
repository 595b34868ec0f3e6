# HSM150 rotary servo, torque-step runs: catalog-only model J w' = tau − B w (data/README.md).
mechanical_1dof:
  mass: 1.2e-4            # J [kg m^2] (catalog)
  gain: 1.0               # input is torque [N m]
  stiffness: null
  viscous: 7.03e-5        # B [N m s/rad] (catalog)
  coulomb: null
  offset: null
  output: velocity        # measured speed [rad/s]
  evaluation: simulation  # open loop from rest
  input_hold: zoh         # torque steps commanded by the drive, held between samples
  calibrate: []
  signals: {time: 'data:0', input: 'data:4', output: 'data:3'}
