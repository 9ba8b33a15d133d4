"""mudsph: parametric SPH campaigns for muddy debris flows (Pasculli et al.)."""

__version__ = "0.1.0"
