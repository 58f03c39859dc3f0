"""Design sessions in Jupyter: :func:`explore`, a live explorer on the compiled engine.

The top layer, beside :mod:`supercav_ctrl.cli`: it imports the layers below and nothing
imports it but the package itself.  ipywidgets is an optional dependency (the
``interactive`` extra), imported only when an explorer is made.
"""

from .explorer import Explorer, explore

__all__ = ["Explorer", "explore"]
