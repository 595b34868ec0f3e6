"""Validation of the diagnosis and identification on data this project's kernels did not make.

`truth_plant` is a second simulator of the winch bench (Eq. 3 plus the physics a real bench
adds), written without any code of the fitted kernels (`motor_model`, `actuator_mechanisms`,
`diagnosis.families`); `real_sets` prepares the public real recordings in data/ for the
diagnosis where a file needs more than its own bytes (a time column).
"""
