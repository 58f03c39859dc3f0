"""The toolbox version (one place; the package and its reports read it)."""

__version__ = "0.3.0"
