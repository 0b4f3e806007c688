"""ddpmi-console: data-driven, priori-model-independent control of continuum manipulators."""

__version__ = "0.1.0"
