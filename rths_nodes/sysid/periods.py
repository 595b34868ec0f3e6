"""Where a bench recording's excitation repeats: the whole periods, after a given sample,
over which the torque command and (when recorded) the carriage z repeat period to period.

Both the noise floor's repeated-periods estimate (sysid.adequacy) and the standard errors'
period inflation (sysid.greybox) count only these periods.  The period itself is found on the
torque by the diagnosis's detector (diagnosis.locate.detect_period: exactly repeating tail,
extended backwards), and the carriage is held to it by locate.repeating_part, so `rths sysid`
and `rths diagnose` agree on what repeats.
"""
from __future__ import annotations

import numpy as np

from rths_nodes.bench_io import BenchRecording
from rths_nodes.diagnosis.locate import Periodicity, detect_period, repeating_part


def periodic_part(rec: BenchRecording, start: int) -> Periodicity | None:
    """The periods of `rec` at or after sample `start` [samples] in which every measured input
    repeats; None without a periodic torque or with fewer than two such periods."""
    per = detect_period(rec.tau_in)
    if per is None:
        return None
    end = per.start + per.periods * per.length
    first = per.start + max(int(np.ceil((start - per.start) / per.length)), 0) * per.length
    inputs = [rec.tau_in] + ([] if rec.z is None else [rec.z])
    return repeating_part(Periodicity(first, per.length, (end - first) // per.length), inputs)
