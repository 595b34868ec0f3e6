"""The body's hydrodynamics: the BEM database (Capytaine), the radiation memory (Cummins)."""
