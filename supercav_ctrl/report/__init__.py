"""Writing results: files (metadata, CSV, JSON) and figures, from data."""

from . import files, plotting

__all__ = ["files", "plotting"]
