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

Where the binaries are loaded from: casadi writes a compiled function's
shared library, and the library a loaded function carries, to a directory
named in the function -- and when a file of that name already exists it
loads *that file* instead (measured: a library put at that path runs its
code in the loading process).  A shared, world-writable ``/tmp`` would let
any local user do that, so compiled libraries live in a directory only the
user can write to (:func:`compile_directory`, mode 0700), and the directory
named in a serialized function -- another user's, another machine's -- is
replaced by the loading user's own before casadi reads it
(:func:`decompress`); loads take turns on a lock there, as casadi writes a
carried library only where no file of its name exists (a simultaneous load
could open a half-written one).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import re
import secrets
import shutil
import stat
import tempfile
import zlib
from pathlib import Path

__all__ = ["cache_dir", "cached", "compress", "decompress", "MAX_ENTRIES",
           "clear_cache", "compile_directory", "c_compiler"]

#: The files of the cache (:func:`cached`): casadi functions and the own integrator's
#: libraries (``engine/ndf.py``).
_PATTERNS = ("*.casadi.z", "*.ndf.z")

#: Entries kept (least recently used beyond this are removed when one is written).
MAX_ENTRIES = 64

_OFF = ("0", "off", "no", "false")


def c_compiler() -> str | None:
    """The C compiler every compiled path uses (the engine's own integrator, ``jit``, the
    exported controller's checks): ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH;
    None if there is none."""
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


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
    # no ordering (as the pruning in cached() needs): a file another process removes
    # meanwhile is no error
    files = [f for p in _PATTERNS for f in root.glob(p)] if root and root.is_dir() else []
    for f in files:
        f.unlink(missing_ok=True)
    return len(files)


def _key(functions, *parts) -> str:
    """The SHA-256 of casadi ``functions`` (one or a list) as they are before compilation,
    with the casadi version, the machine and ``parts`` (the compilation options)."""
    import casadi as ca

    h = hashlib.sha256()
    for part in (ca.__version__, platform.machine(), platform.system(), *parts):
        h.update(str(part).encode())
        h.update(b"\0")
    for fn in functions if isinstance(functions, (list, tuple)) else [functions]:
        h.update(fn.serialize().encode())
    return h.hexdigest()


def cached(name: str, build, load=bytes, dump=bytes) -> tuple[object, bool, bytes | None]:
    """``build()`` -- something compiled -- from the cache entry ``name`` if it holds it.

    Parameters
    ----------
    name : str
        The entry's file name: its key (:func:`_key` of what is compiled) and kind.
    build : callable
        Returns the compiled thing (called on a miss).
    load, dump : callable
        An entry's bytes to the thing (raising if they are damaged) and back: for a
        casadi function :func:`decompress` and :func:`compress`; by default the thing
        is the bytes (a compiled library).

    Returns
    -------
    (object, bool, bytes or None)
        The compiled thing, whether it came from the cache, and its bytes (None when
        caching is off).  Keep the bytes to pickle a casadi function: casadi cannot
        serialize a loaded binary again.
    """
    root = cache_dir()
    if root is None:
        return build(), False, None
    path = root / name
    if path.is_file():
        try:
            data = path.read_bytes()
            value = load(data)
        except Exception:  # damaged or from an incompatible build: compiled again
            path.unlink(missing_ok=True)
        else:
            with contextlib.suppress(OSError):
                os.utime(path)  # recently used: kept by the pruning
            return value, True, data
    value = build()
    data = dump(value)
    with contextlib.suppress(OSError):  # a cache that cannot be written: no caching
        root.mkdir(parents=True, exist_ok=True)
        write_atomic(path, data)
        # the least recently used beyond MAX_ENTRIES go
        files = sorted((f for pattern in _PATTERNS for f in root.glob(pattern)),
                       key=lambda f: f.stat().st_mtime, reverse=True)
        for f in files[MAX_ENTRIES:]:
            f.unlink(missing_ok=True)
    return value, False, data


def write_atomic(path: Path, data: bytes) -> None:
    """``data`` to ``path`` atomically: a reader (another process) sees the old file or the
    whole new one, never a part; the temporary file is removed if the write fails."""
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as f:
        try:
            f.write(data)
            f.close()
            os.replace(f.name, path)
        except BaseException:
            Path(f.name).unlink(missing_ok=True)
            raise


# ----------------------------------------------------------------------------- binaries
#: Parent of the private binary directory: POSIX ``/tmp`` (the same path on every
#: machine, so the directory named in a function has the same length everywhere);
#: elsewhere, or without a writable ``/tmp``, casadi's default (the current directory).
_ROOT = "/tmp" if os.name == "posix" and os.path.isdir("/tmp") and os.access("/tmp", os.W_OK) \
    else None
_PREFIX = "supercav_ctrl_jit_"
#: A binary directory, as it appears in a serialized function (a length-prefixed string
#: of the decoded serialization).
_DIRECTORY = re.compile(rb"/tmp/" + _PREFIX.encode() + rb"[0-9a-f]{16}/")
_MINE: list = []  # this process's directory, once checked


def _private(path: str) -> bool:
    """Whether ``path`` is a real directory of this user that nobody else can write to."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o077


def compile_directory() -> str:
    """Where compiled libraries are written and loaded from (``jit_options "directory"``).

    One directory per user, ``/tmp/supercav_ctrl_jit_<16 hex digits of the user>/``,
    made with mode 0700 (again if something cleaned ``/tmp`` since); if someone else
    holds that name, a random one of the same form.  ``""`` (casadi's default, the current
    directory) where there is no ``/tmp``.
    """
    if _ROOT is None:
        return ""
    if _MINE and _private(_MINE[0]):
        return _MINE[0]
    user = hashlib.sha256(f"supercav_ctrl {os.getuid()}".encode()).hexdigest()[:16]
    first = _MINE[0] if _MINE else f"{_ROOT}/{_PREFIX}{user}/"  # the same one, made again
    for path in (first, *(f"{_ROOT}/{_PREFIX}{secrets.token_hex(8)}/" for _ in range(100))):
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
        except OSError:
            break
        if _private(path):
            _MINE[:] = [path]
            return path
    raise OSError(f"cannot make a private directory for compiled libraries in {_ROOT}")


def _encoded(raw: bytes) -> str:
    """Bytes as casadi's serialization writes them: text, one byte as two letters ``a``-``p``,
    low nibble first."""
    return "".join(chr(97 + (c & 15)) + chr(97 + (c >> 4)) for c in raw)


def _decoded(text: str) -> bytes:
    """The inverse of :func:`_encoded` (a serialization's bytes, to read them)."""
    return bytes(((ord(hi) - 97) << 4) | (ord(lo) - 97) for lo, hi in zip(text[::2], text[1::2],
                                                                       strict=True))


#: :data:`_DIRECTORY` as it appears in the encoded text (:func:`_encoded`): the letters of
#: ``/tmp/`` and the prefix, 16 hex digits (``0``-``9`` are ``[a-j]d``, ``a``-``f`` are
#: ``[b-g]g``) and the slash's letters.
_ENCODED_DIRECTORY = re.compile(_encoded(f"/tmp/{_PREFIX}".encode()) + "(?:[a-j]d|[b-g]g){16}"
                                + _encoded(b"/"))


def _relocated(text: str) -> str:
    """A serialized function whose libraries will be written to (and loaded from) this
    user's private directory, whichever such directory the serialization names: replaced
    by one of the same length, so every length prefix stays right.  Searched in the
    encoded text with one regular expression (:data:`_ENCODED_DIRECTORY`; a match at an odd
    offset straddles two bytes, no name: kept as it is)."""
    if _ROOT is None:
        return text
    mine = _encoded(compile_directory().encode())
    return _ENCODED_DIRECTORY.sub(lambda m: m.group(0) if m.start() % 2 else mine, text)


def compress(fn) -> bytes:
    """A casadi function's serialization, zlib-compressed (a compiled one: with its binary)."""
    return zlib.compress(fn.serialize().encode(), 1)


def decompress(data: bytes):
    """The casadi function of :func:`compress`'s bytes (its libraries written to and loaded
    from this user's private directory, never from the one named in the bytes).

    Loads of one user are one at a time: casadi writes a library it carries only if no
    file of that name exists, so a second process loading the same function at the same
    moment could open the first one's half-written file (measured: one load in about
    fifteen simultaneous pairs failed with "cannot open shared object").
    """
    import casadi as ca

    text = _relocated(zlib.decompress(data).decode())
    if _ROOT is None:
        return ca.Function.deserialize(text)
    import fcntl

    with open(compile_directory() + ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        return ca.Function.deserialize(text)
