"""The package's version (the lowest layer: every module may read it)."""

__version__ = "0.2.0"
