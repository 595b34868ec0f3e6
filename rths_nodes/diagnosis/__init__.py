"""Model-mismatch diagnosis (issue #4): locate where a nominal model misses the recordings, name
the missing physics from a library of mechanisms, model it, and show the held-out fit improve.

Pipeline (one module per box):

    families/      the model families behind one interface (`ModelFamily`): `actuator` (Eq. 3)
                   and `mechanical_1dof`; a new family is one new module
    mechanisms.py  the library of candidate mechanisms (names, bounds, what separates them)
    locate.py      noise floor and where the residual exceeds it (time, frequency, regime)
    selection.py   bounded fits, forward selection with an information criterion and a
                   held-out test
    report.py      report.json, report.md with plots, the improved model YAML
    concealed.py   truth-plant generator of bench recordings with hidden effects
    cli.py         `rths diagnose`
"""
from rths_nodes.diagnosis.families import load_model, ModelFamily  # noqa: F401

