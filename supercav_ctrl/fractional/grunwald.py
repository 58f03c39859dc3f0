"""The Grunwald-Letnikov fractional derivative or integral of a sampled signal.

A time-domain reference for the Oustaloup filters (:mod:`.oustaloup`), of first
order in the sample time h; the lower terminal is t = 0.
"""

from __future__ import annotations

import operator

import numpy as np

from ..model.errors import InputError, check_number
from .oustaloup import _real

__all__ = ["grunwald_letnikov_weights", "grunwald_letnikov"]


def grunwald_letnikov_weights(alpha: float, n: int) -> np.ndarray:
    """First ``n`` Grunwald-Letnikov weights w_j = (-1)^j binom(alpha, j).

    Computed by the recursion w_0 = 1, w_j = w_{j-1} (1 - (alpha + 1)/j).

    Parameters
    ----------
    alpha : float
        Order (any finite real; negative for a fractional integral).
    n : int
        Number of weights (>= 0).
    """
    alpha = _real("alpha", alpha)
    n = check_number("n", operator.index(n), 0, integer=True)
    factors = np.ones(n)
    j = np.arange(1, n)
    factors[1:] = 1.0 - (alpha + 1.0) / j
    return np.cumprod(factors)


def grunwald_letnikov(f, h: float, alpha: float, *, axis: int = -1) -> np.ndarray:
    """Grunwald-Letnikov fractional derivative (alpha > 0) or integral (alpha < 0).

    For samples f_n = f(n h), n = 0, 1, ..., of a signal that is zero before
    t = 0, returns

        D^alpha f(n h) ~ h^-alpha sum_{j=0}^{n} w_j f_{n-j},

    with the weights of :func:`grunwald_letnikov_weights`.  This is the
    Riemann-Liouville operator with lower terminal 0 (for f(0) != 0 it includes
    the response to the jump at t = 0, e.g. D^alpha 1 = t^-alpha / Gamma(1 - alpha)).

    Parameters
    ----------
    f : array_like
        Samples on the uniform grid t = 0, h, 2h, ... along ``axis``.
    h : float
        Sample time [s] (> 0).
    alpha : float
        Order (finite).  ``alpha = 0`` returns a copy of ``f``; positive
        integers give backward differences.
    axis : int
        Time axis of ``f``.

    Returns
    -------
    ndarray
        Same shape as ``f``.

    Notes
    -----
    The error at a fixed t > 0 is O(h) for the power laws t^p (p > -1) and
    smooth signals; near t = 0 it is larger where the result is singular.
    Long signals are convolved with the FFT (absolute error ~ 1e-15 times the
    largest term), short ones directly.
    """
    h = _real("h", h, 0, open_low=True, unit="s")
    alpha = _real("alpha", alpha)
    f = np.asarray(f, dtype=float)
    if f.ndim == 0:
        raise InputError("f must have at least one dimension (samples in time)")
    if not np.all(np.isfinite(f)):
        raise InputError("f contains values that are not finite")
    f = np.moveaxis(f, axis, -1)
    n = f.shape[-1]
    w = grunwald_letnikov_weights(alpha, n)
    if n <= 4096:
        out = np.apply_along_axis(lambda x: np.convolve(x, w)[:n], -1, f)
    else:
        from scipy.signal import fftconvolve

        shape = (1,) * (f.ndim - 1) + (n,)
        out = fftconvolve(f, w.reshape(shape), axes=-1)[..., :n]
    return np.moveaxis(out * h**-alpha, -1, axis)
