"""Froude similitude between the 1:λ lab model and full scale (DESIGN §3).

This module owns every lab <-> full conversion; nothing else in the project multiplies by λ.
Full-scale value = factor(quantity) × lab value.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

QUANTITIES = ('length', 'time', 'velocity', 'acceleration', 'angle', 'angular_velocity',
              'force', 'moment', 'mass', 'stiffness')


@dataclass(frozen=True)
class FroudeScaling:
    """Scale factors full/lab for λ and the two water densities."""

    scale: float = 12.0        # λ_L [-]
    rho_full: float = 1025.0   # sea water [kg/m^3]
    rho_lab: float = 1000.0    # flume fresh water [kg/m^3]

    def __post_init__(self):
        for name in ('scale', 'rho_full', 'rho_lab'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'Froude {name} must be a positive number, got {value}')

    @functools.cached_property
    def _factors(self) -> dict[str, float]:
        lam = self.scale
        density = self.rho_full / self.rho_lab
        return {
            'length': lam,
            'time': math.sqrt(lam),
            'velocity': math.sqrt(lam),
            'acceleration': 1.0,
            'angle': 1.0,
            'angular_velocity': 1.0 / math.sqrt(lam),
            'force': lam ** 3 * density,
            'moment': lam ** 4 * density,
            'mass': lam ** 3 * density,
            'stiffness': lam ** 2 * density,   # force / length
        }

    def factor(self, quantity: str) -> float:
        """Full/lab ratio of a quantity (one of QUANTITIES)."""
        try:
            return self._factors[quantity]
        except KeyError:
            raise ValueError(f'unknown Froude quantity {quantity!r}; known: {QUANTITIES}') from None

    def to_full(self, value, quantity: str):
        """Lab-scale value(s) -> full scale."""
        return np.multiply(value, self.factor(quantity))

    def to_lab(self, value, quantity: str):
        """Full-scale value(s) -> lab scale."""
        return np.divide(value, self.factor(quantity))
