"""racer_real: RACER (rich-language-guided failure recovery) on a real Franka Panda + RealSense D455,
and in a Drake twin of that station."""

__version__ = "0.1.0"
