"""The library of candidate mechanisms: names, parameters, bounds and what separates them.

Every candidate the diagnosis may name is listed here once, with its parameters (name, unit,
physical bounds) and the regime in which it leaves its signature.  A model family
(`families/`) says which of them it can represent and how; this module holds no numerics.

Names (as they appear in report.json):

    coulomb_friction     constant friction opposing motion (added to any nominal Coulomb term)
    stribeck_friction    extra static friction decaying with speed: F_s·exp(−(v/v_s)²)·sgn v
    presliding_friction  the friction law with a bristle (LuGre; Dahl without bristle damping):
                         F = σ0·z + σ1·ż, ż = v − σ0·|v|/g(v)·z, in place of g(v)·sgn v —
                         an elastic presliding displacement of about g/σ0 before sliding
    regularised_friction the friction law smoothed: g(v)·tanh(v/v_r) in place of g(v)·sgn v
                         (no sticking: creep at any force below breakaway)
    viscous_friction     friction proportional to speed (added to any nominal viscous term)
    quadratic_friction   friction c_q·v·|v| (drag growing with the square of speed)
    cable_damping        rate-dependent line force the load cell sees: c·ė (Kelvin–Voigt)
    cable_viscoelastic   dynamic stiffness above static: a Maxwell arm k_2, relaxation time τ_v
    slack                tension-only line with slack length δ (loose connection)
    stiffness_hardening  cubic spring term k_3·e³ in the line (or k_3·q³ for 1-DOF)
    time_delay           transport delay d of the input
    backlash             play of half-width h between input shaft and load (1-DOF only)
    input_saturation     input clipped at ±u_max
    offset               constant output offset (load-cell zero) or constant force
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ParameterSpec:
    """One mechanism parameter: name, unit, lower/upper physical bound, typical scale, and
    whether a bound is the fastest law the family's substeps resolve (`resolution`: 'lower',
    'upper' or None): a fit that reaches it wants a faster law, not a different term."""

    name: str
    unit: str
    lower: float
    upper: float
    scale: float = 1.0
    resolution: str | None = None


@dataclass(frozen=True)
class Mechanism:
    """A library entry: what it is, where it shows, and what can be mistaken for it."""

    name: str
    description: str
    signature: str                    # the regime in which the mechanism leaves its mark
    confusable_with: tuple[str, ...] = ()
    separating_experiment: dict[str, str] = field(default_factory=dict)
    requires: tuple[str, ...] = ()    # terms that must be present first (nested mechanisms)


INF = float('inf')

LIBRARY: dict[str, Mechanism] = {m.name: m for m in (
    Mechanism('coulomb_friction', 'constant friction opposing the motion',
              'a step in the residual at velocity reversals, sign of velocity',
              ('offset', 'stribeck_friction', 'viscous_friction', 'presliding_friction',
               'regularised_friction'),
              {'offset': 'a run that moves in both directions (velocity reversals): Coulomb '
                         'friction changes sign with the velocity, an offset does not',
               'stribeck_friction': 'constant-velocity steps at several low speeds: Stribeck '
                                    'friction decays with speed, Coulomb friction does not',
               'viscous_friction': 'constant-velocity steps at two or more speeds of one sign'}),
    Mechanism('stribeck_friction', 'static friction above Coulomb, decaying with speed',
              'neighbourhoods of velocity reversals, low-speed bins',
              ('coulomb_friction',),
              {'coulomb_friction': 'constant-velocity steps at several low speeds'},
              requires=('coulomb_friction',)),
    Mechanism('presliding_friction', 'elastic presliding contact before sliding (LuGre '
              'bristle; Dahl when the bristle damping is zero)',
              'velocity reversals and small-amplitude motion below breakaway: force rising '
              'with displacement since the last reversal, hysteresis loops in force vs. q',
              ('coulomb_friction', 'regularised_friction', 'viscous_friction'),
              {'coulomb_friction': 'small-amplitude force oscillations below the breakaway '
                                   'force, position measured: the set-valued law does not '
                                   'move at all, a bristle moves elastically by about '
                                   'force/σ0 with a hysteresis loop',
               'regularised_friction': 'a constant force held below breakaway: the tanh law '
                                       'creeps at constant speed v_r·atanh(F/F_c), a '
                                       'bristle settles at a deflection and holds',
               'viscous_friction': 'slow reversals at two speeds: the presliding transition '
                                   'takes the same displacement (≈ F_c/σ0) at any speed, a '
                                   'viscous (or tanh) law takes the same speed'},
              requires=('coulomb_friction',)),
    Mechanism('regularised_friction', 'the friction law smoothed through zero speed (tanh)',
              'neighbourhoods of velocity reversals, low-speed bins: friction growing '
              'proportionally to the speed below v_r',
              ('presliding_friction', 'viscous_friction', 'coulomb_friction'),
              {'presliding_friction': 'a constant force held below breakaway: the tanh law '
                                      'creeps, a bristle holds',
               'viscous_friction': 'constant-velocity steps well above v_r: a tanh law '
                                   'saturates at F_c, viscous friction keeps growing',
               'coulomb_friction': 'a constant force held below breakaway, position '
                                   'measured: the set-valued law sticks, a tanh law creeps'},
              requires=('coulomb_friction',)),
    Mechanism('viscous_friction', 'friction proportional to the speed',
              'residual proportional to the velocity, growing with speed',
              ('cable_damping', 'quadratic_friction', 'coulomb_friction'),
              {'cable_damping': 'a moving-carriage test at several loading rates with the motor '
                                'angle recorded: cable damping changes the line force at a '
                                'given motor speed, motor friction does not',
               'quadratic_friction': 'constant-velocity steps at widely different speeds',
               'coulomb_friction': 'constant-velocity steps at two or more speeds'}),
    Mechanism('quadratic_friction', 'friction growing with the square of the speed',
              'high-speed bins, residual ∝ v·|v|',
              ('viscous_friction',),
              {'viscous_friction': 'constant-velocity steps at widely different speeds'}),
    Mechanism('cable_damping', 'rate-dependent line force seen by the load cell (c·ė)',
              'high loading-rate segments, residual in quadrature with the line stretch',
              ('viscous_friction', 'cable_viscoelastic'),
              {'viscous_friction': 'a moving-carriage test at several loading rates with the '
                                   'motor angle recorded',
               'cable_viscoelastic': 'a frequency sweep spanning the relaxation time: a '
                                     'Maxwell arm saturates, a damper keeps growing with rate'}),
    Mechanism('cable_viscoelastic', 'dynamic line stiffness above the static one (Maxwell arm)',
              'force–stretch relation that differs between slow and fast loading',
              ('cable_damping', 'stiffness_hardening'),
              {'cable_damping': 'a frequency sweep spanning the relaxation time',
               'stiffness_hardening': 'static load steps at several tension levels'}),
    Mechanism('slack', 'tension-only line with slack length (loose connection)',
              'low-tension bins, the ramp-in from zero tension',
              ('offset', 'stiffness_hardening'),
              {'offset': 'a slow ramp from zero tension with the motor angle recorded',
               'stiffness_hardening': 'a slow ramp from zero tension to the rated load'}),
    Mechanism('stiffness_hardening', 'cubic stiffening of the spring',
              'high-load (large stretch) bins, odd harmonics',
              ('cable_viscoelastic', 'slack'),
              {'cable_viscoelastic': 'static load steps at several tension levels',
               'slack': 'a slow ramp from zero tension to the rated load'}),
    Mechanism('time_delay', 'transport delay of the input',
              'residual ∝ input rate, phase error growing linearly with frequency',
              ('viscous_friction', 'cable_damping'),
              {'viscous_friction': 'a multisine to high frequency: a delay adds phase '
                                   'linearly in frequency without changing the gain',
               'cable_damping': 'a multisine to high frequency'}),
    Mechanism('backlash', 'play between the input shaft and the load',
              'neighbourhoods of velocity reversals, position bins',
              ('coulomb_friction',),
              {'coulomb_friction': 'slow reversals with a position measurement on both sides '
                                   'of the transmission'}),
    Mechanism('input_saturation', 'input clipped at ±u_max',
              'bins of large input, odd harmonics at large amplitude',
              ('stiffness_hardening',),
              {'stiffness_hardening': 'input steps of increasing size at rest'}),
    Mechanism('offset', 'constant output offset (sensor zero) or constant force',
              'every regime alike: a non-zero mean residual',
              ('coulomb_friction', 'slack'),
              {'coulomb_friction': 'a run that moves in both directions',
               'slack': 'a slow ramp from zero tension with the motor angle recorded'}),
)}

NAMES = tuple(LIBRARY)


def separating_experiment(name: str, other: str) -> str:
    """The experiment that would tell mechanism `name` from `other` (either order)."""
    a = LIBRARY[name].separating_experiment.get(other)
    b = LIBRARY[other].separating_experiment.get(name) if other in LIBRARY else None
    return a or b or (f'an excitation that drives the regimes of both: {LIBRARY[name].signature}'
                      f' / {LIBRARY[other].signature if other in LIBRARY else other}')
