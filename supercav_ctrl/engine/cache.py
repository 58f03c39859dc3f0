"""Compiled-to-C functions kept on disk, so a loop is compiled once per machine, not per command.

Compiling the AFOSMC loop to C takes about 3 s -- a third of a 1,000-point
sweep.  Every number of a loop is a run-time parameter (a new gain, beta or
vehicle speed is a new parameter vector, not a new compilation), so the
functions a sweep, a robust study or ``simulate(..., jit=True)`` compiles are
the same for every study of a structure on a grid.  :func:`cached` keeps
them: the key is the SHA-256 of the function *before* compilation (casadi's
serialization: every expression, sparsity, option and the time grid), with
the casadi version, the machine and the compiler flags; the value is the
compiled function serialized with its binary embedded, zlib-compressed (about
0.6 MB for the AFOSMC's 10-s run).  A hit loads in about 0.3 s.

Where: ``$SUPERCAV_CTRL_CACHE`` if set (``0``, ``off`` or ``no`` turns the
cache off), else ``$XDG_CACHE_HOME/supercav_ctrl/compiled`` (default
``~/.cache/supercav_ctrl/compiled``).  The newest :data:`MAX_ENTRIES` files
are kept.  An unreadable or damaged entry is compiled again and replaced; a
directory that cannot be written only means no caching.
"""

from __future__ import annotations

import hashlib
import os
import platform
import tempfile
import zlib
from pathlib import Path

__all__ = ["cache_dir", "cached", "compress", "decompress", "MAX_ENTRIES", "clear_cache"]

#: Entries kept (least recently used beyond this are removed when one is written).
MAX_ENTRIES = 64

_OFF = ("0", "off", "no", "false")


def cache_dir() -> Path | None:
    """The directory of compiled functions, or None when caching is off."""
    env = os.environ.get("SUPERCAV_CTRL_CACHE")
    if env is not None:
        return None if env.strip().lower() in (*_OFF, "") else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "supercav_ctrl" / "compiled"


def clear_cache() -> int:
    """Remove every cached function; the number of files removed."""
    root = cache_dir()
    if root is None or not root.is_dir():
        return 0
    n = 0
    for f in root.glob("*.casadi.z"):
        f.unlink(missing_ok=True)
        n += 1
    return n


def _key(plain, options) -> str:
    import casadi as ca

    h = hashlib.sha256()
    for part in (ca.__version__, platform.machine(), platform.system(), repr(options)):
        h.update(part.encode())
        h.update(b"\0")
    h.update(plain.serialize().encode())
    return h.hexdigest()


def _prune(root: Path) -> None:
    files = sorted(root.glob("*.casadi.z"), key=lambda f: f.stat().st_mtime, reverse=True)
    for f in files[MAX_ENTRIES:]:
        f.unlink(missing_ok=True)


def cached(plain, build, options) -> tuple[object, bool, bytes | None]:
    """``build()`` -- ``plain`` compiled to C -- from the cache if it holds it.

    Parameters
    ----------
    plain : casadi.Function
        The function as it is before compilation (the key).
    build : callable
        Returns the compiled function (called on a miss).
    options : object
        The compilation options (part of the key, by ``repr``).

    Returns
    -------
    (casadi.Function, bool, bytes or None)
        The compiled function, whether it came from the cache, and its
        compressed serialization (None when caching is off).  Keep the bytes
        to pickle the function: casadi cannot serialize a loaded binary again.
    """
    root = cache_dir()
    if root is None:
        return build(), False, None
    path = root / f"{_key(plain, options)}.casadi.z"
    if path.is_file():
        try:
            data = path.read_bytes()
            fn = decompress(data)
        except Exception:  # damaged or from an incompatible build: compile again
            path.unlink(missing_ok=True)
        else:
            try:
                os.utime(path)
            except OSError:
                pass
            return fn, True, data
    fn = build()
    data = compress(fn)
    tmp = None
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=root, suffix=".tmp", delete=False) as f:
            tmp = f.name
            f.write(data)
        os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
        tmp = None
        _prune(root)
    except OSError:
        pass
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return fn, False, data


def compress(fn) -> bytes:
    """A casadi function's serialization, zlib-compressed (a compiled one: with its binary)."""
    return zlib.compress(fn.serialize().encode(), 1)


def decompress(data: bytes):
    """The casadi function of :func:`compress`'s bytes."""
    import casadi as ca

    return ca.Function.deserialize(zlib.decompress(data).decode())
