"""Old names that keep working for one release, with a ``DeprecationWarning`` naming the new.

Version 0.3 gave every concept one name (``docs/architecture.md``, *Names*).  What a
user's code called in 0.2 still works in 0.3: a renamed keyword argument through
:func:`renamed`, a renamed function or class through a wrapper that calls :func:`warn`;
each use warns once per place, naming what to write instead.  They go in 0.4.
"""

from __future__ import annotations

import functools
import warnings

__all__ = ["renamed", "warn"]


def warn(old: str, new: str, stacklevel: int = 3) -> None:
    """The one ``DeprecationWarning`` text: ``old`` is deprecated, use ``new``."""
    warnings.warn(f"{old} is deprecated since supercav_ctrl 0.3 and goes in 0.4; use {new}",
                  DeprecationWarning, stacklevel=stacklevel)


def renamed(**names):
    """Decorator: the keyword arguments ``old=new`` of a function are accepted under their
    old names (with a warning) for one release."""

    def decorate(fn):
        name = fn.__qualname__.replace(".__init__", "")

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            for old, new in names.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{name}() got both {old}= (deprecated) and {new}=")
                    warn(f"{name}({old}=...)", f"{new}=")
                    kwargs[new] = kwargs.pop(old)
            return fn(*args, **kwargs)

        return wrapper

    return decorate

