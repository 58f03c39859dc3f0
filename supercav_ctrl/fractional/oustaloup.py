"""Fractional-order operators: Oustaloup filters as python-control blocks, and a reference.

The AFOSMC needs D^(1-beta) and D^(-beta) (orders near 0.95 and -0.05) acting
on live signals.  This module realizes s^alpha, -1 < alpha < 1, by rational
filters that are accurate on a chosen band [wb, wh] [rad/s]:

* :func:`oustaloup_zpk` -- the exact zeros, poles and gain of Oustaloup's
  recursive approximation (``method="oustaloup"``) or of the refined filter of
  Xue, Chen & Atherton (``method="refined"``);
* :func:`oustaloup` -- one SISO ``control.StateSpace`` block, realized as a
  cascade of first-order sections (or, on request, a balanced diagonal form)
  whose frequency response matches the zero-pole-gain product to within a few
  eps |D| / |G(j w)| (<= 2e-10 relative on [1e-3, 1e3], N <= 10); the
  companion form that ``ct.ss(ct.tf(...))`` gives has cond(A) ~ 1e11-1e17 there;
* :func:`oustaloup_bank` -- several such filters in one block-diagonal MIMO
  block with named inputs and outputs (one subsystem in ``interconnect``
  instead of several);
* :mod:`.grunwald` -- the Grunwald-Letnikov reference of a sampled signal, and
  :mod:`.accuracy` -- how close a filter is to s^alpha (the ``supercav-ctrl
  fractional`` table and figure), live beside this module.

``docs/fractional.md`` gives the formulas, the accuracy table and the band and
order recommended for the controllers (:data:`CONTROLLER_OUSTALOUP`).

Conventions: zeros and poles are s-plane roots (scipy's convention,
G(s) = k prod(s - z) / prod(s - p)); frequencies are in rad/s; the lower
terminal of every fractional operator is t = 0 (signals are zero before it).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import control as ct
import numpy as np

from ..model.errors import InputError, check_choice, check_number
from ..model.fielddoc import Replaceable, document_fields

__all__ = [
    "METHODS",
    "FORMS",
    "OustaloupSettings",
    "CONTROLLER_OUSTALOUP",
    "oustaloup_zpk",
    "zpk_frequency_response",
    "oustaloup",
    "oustaloup_bank",
]

#: Approximation methods: Oustaloup's recursive filter and the refined filter.
METHODS = ("oustaloup", "refined")

#: State-space forms: ``"cascade"`` (default, first-order sections) and
#: ``"modal"`` (diagonal A from partial fractions, balanced B and C).
FORMS = ("cascade", "modal")

# Relative gap below which two poles count as coincident (the diagonal
# realization needs distinct poles).
_POLE_GAP = 1e-9


# ----------------------------------------------------------------------------- validation
def _real(name: str, value, low=None, high=None, **bounds) -> float:
    """``value`` as a float: ``TypeError`` if it is no real number, else
    :func:`~supercav_ctrl.model.errors.check_number` of it (finite, within ``low``, ``high``
    and the ``bounds`` options)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    return check_number(name, float(value), low, high, **bounds)


def _check_alpha(alpha) -> float:
    alpha = _real("alpha", alpha)
    if not -1.0 < alpha < 1.0:
        raise InputError(
            f"alpha = {alpha!r} is out of range: the filters realize s^alpha for "
            f"-1 < alpha < 1; for other orders compose the fractional part with "
            f"integer powers of s (e.g. s^-1.5 = s^-1 * s^-0.5)"
        )
    return alpha


#: Bounds of an approximation band [rad/s] and of its width (wh/wb): beyond them the
#: realizations lose every digit to cancellation (the error grows like (wh/wb)^alpha eps).
BAND_LIMITS = (1e-8, 1e8)
MAX_BAND_RATIO = 1e10
#: Largest Oustaloup order N (2N+1 zeros and poles per filter).
MAX_ORDER = 40


# ----------------------------------------------------------------------------- settings
@document_fields
@dataclasses.dataclass(frozen=True)
class OustaloupSettings(Replaceable):
    """Band, order and method of the Oustaloup filters of a design (validated).

    A result that uses fractional operators records these settings with it.

    Examples
    --------
    >>> s = OustaloupSettings(wb=1e-2, wh=1e3, N=5)
    >>> s.filter(0.95, input="e", output="De").nstates
    11
    """

    wb: float = 1e-3
    """Lower edge of the approximation band [rad/s] (> 0)."""
    wh: float = 1e3
    """Upper edge of the approximation band [rad/s] (> wb)."""
    N: int = 5
    """Order: the Oustaloup product has 2N+1 zeros and poles (integer >= 1)."""
    method: str = "oustaloup"
    """``"oustaloup"`` (Oustaloup's recursive filter) or ``"refined"`` (Xue-Chen-Atherton)."""
    b: float = 10.0
    """Refined filter only: weighting constant b [-] (> 0; Xue et al. recommend 10)."""
    d: float = 9.0
    """Refined filter only: weighting constant d [-] (> 0; Xue et al. recommend 9)."""
    form: str = "cascade"
    """State-space form: ``"cascade"`` (first-order sections) or ``"modal"`` (diagonal)."""

    def __post_init__(self):
        lo, hi = BAND_LIMITS  # the upper band edge wh must exceed wb
        wb = _real("wb", self.wb, lo, unit="rad/s")
        wh = _real("wh", self.wh, wb, hi, open_low=True, unit="rad/s")
        check_number("wh/wb", wh / wb, high=MAX_BAND_RATIO)  # the band's width
        check_number("N", self.N, 1, MAX_ORDER, integer=True, strict=True)
        check_choice("method", self.method, METHODS)
        check_choice("form", self.form, FORMS)
        if self.method != "refined":
            return
        b = _real("b", self.b, 0, open_low=True)
        d = _real("d", self.d, 0, open_low=True)
        if not d * wb / b < b * wh / d:
            raise InputError(
                f"b = {b!r}, d = {d!r} are invalid for the band [{wb!r}, {wh!r}] rad/s: the "
                f"refined filter needs d wb / b < b wh / d, i.e. (d/b)^2 < wh/wb"
            )

    def as_dict(self) -> dict:
        """Plain dictionary of the fields (for ``metadata.json``)."""
        return dataclasses.asdict(self)

    def zpk(self, alpha: float):
        """Zeros, poles and gain of the filter of order ``alpha`` (see :func:`oustaloup_zpk`;
        the state-space ``form`` does not enter them)."""
        return oustaloup_zpk(alpha, **{k: v for k, v in self.as_dict().items() if k != "form"})

    def filter(self, alpha: float, *, name=None, input="u", output="y") -> ct.StateSpace:
        """SISO block of order ``alpha`` (see :func:`oustaloup`)."""
        return oustaloup(alpha, **self.as_dict(), name=name, input=input, output=output)

    def bank(self, specs, *, name=None) -> ct.StateSpace:
        """Block-diagonal bank of filters (see :func:`oustaloup_bank`)."""
        return oustaloup_bank(specs, **self.as_dict(), name=name)


#: Oustaloup settings recommended for the AFOSMC's D^0.95 and D^-0.05
#: (signals of 0.1-100 rad/s over 10 s), in modal form (A diagonal: the compiled
#: loop's right-hand side is half as long as with the cascade); ``docs/fractional.md``
#: gives the measurements behind the choice.
CONTROLLER_OUSTALOUP = OustaloupSettings(wb=1e-3, wh=1e3, N=5, method="oustaloup",
                                         form="modal")


# ----------------------------------------------------------------------------- zpk
def _oustaloup_roots(alpha: float, wb: float, wh: float, N: int):
    """Corner frequencies w'_k (zeros) and w_k (poles), k = -N..N, of Oustaloup's filter."""
    k = np.arange(-N, N + 1, dtype=float)
    span = math.log(wh / wb)
    zero_w = np.exp(math.log(wb) + (k + N + 0.5 * (1.0 - alpha)) / (2 * N + 1) * span)
    pole_w = np.exp(math.log(wb) + (k + N + 0.5 * (1.0 + alpha)) / (2 * N + 1) * span)
    return zero_w, pole_w


def _quadratic_roots(a: float, b: float, c: float) -> np.ndarray:
    """Real roots of a s^2 + b s + c (b > 0, b^2 > 4ac), without cancellation."""
    disc = b * b - 4.0 * a * c
    r1 = (-b - math.sqrt(disc)) / (2.0 * a)
    return np.array([r1, c / (a * r1)])


def oustaloup_zpk(
    alpha: float,
    wb: float = 1e-3,
    wh: float = 1e3,
    N: int = 5,
    *,
    method: str = "oustaloup",
    b: float = 10.0,
    d: float = 9.0,
):
    """Zeros, poles and gain of a rational approximation of s^alpha on [wb, wh].

    Parameters
    ----------
    alpha : float
        Order, -1 < alpha < 1 (negative: fractional integral).  ``alpha = 0``
        gives the identity (no zeros, no poles, gain 1).
    wb, wh : float
        Approximation band [rad/s], 0 < wb < wh.
    N : int
        Order of the approximation (integer >= 1): 2N+1 zeros and poles.
    method : {"oustaloup", "refined"}
        ``"oustaloup"``: Oustaloup's recursive filter,

            G(s) = wh^alpha prod_{k=-N}^{N} (s + w'_k) / (s + w_k),
            w'_k = wb (wh/wb)^((k + N + (1 - alpha)/2) / (2N + 1)),
            w_k  = wb (wh/wb)^((k + N + (1 + alpha)/2) / (2N + 1)).

        ``"refined"``: the refined filter of Xue, Chen & Atherton for
        0 < alpha < 1, with Oustaloup's product taken on the widened band
        [d wb / b, b wh / d],

            G(s) = (b wh / d)^alpha
                   (d s^2 + b wh s) / (d (1 - alpha) s^2 + b wh s + d alpha wb wh)
                   prod_{k=-N}^{N} (s + w'_k) / (s + w_k),

        which has 2N+3 zeros and poles (one zero at s = 0).  For
        -1 < alpha < 0 it is s^-1 times the refined filter of order 1 + alpha,
        the zero at the origin cancelling the integrator (2N+2 zeros, 2N+3
        poles: strictly proper, finite DC gain).
    b, d : float
        Refined filter only (ignored by ``"oustaloup"``): weighting constants,
        b, d > 0 with (d/b)^2 < wh/wb; Xue et al. recommend b = 10, d = 9.

    Returns
    -------
    zeros, poles : ndarray
        Real, negative (or zero) s-plane roots, sorted by increasing magnitude.
    gain : float
        k in G(s) = k prod(s - zeros) / prod(s - poles).

    Raises
    ------
    ValueError
        If alpha is not finite or not in (-1, 1), wb <= 0, wh <= wb, N is not
        an integer >= 1, the method is unknown, or b, d are invalid.

    Notes
    -----
    Oustaloup's filter is exact in magnitude at the band centre sqrt(wb wh)
    (the zeros and poles are symmetric about it in log frequency).  The
    refined filter follows from s^alpha = (b wh/d)^alpha R(s)
    ((s + wb')/(s + wh'))^alpha with wb' = d wb/b, wh' = b wh/d, where the
    rational R(s) above equals ((1 + s/wh') / (1 + wb'/s))^alpha to first order
    and Oustaloup's product on [wb', wh'] approximates the last factor (the
    constant term d alpha wb wh reduces to the d alpha of the literature when
    wb wh = 1).  Published implementations use the constant (d wh / b)^alpha
    instead of (b wh / d)^alpha; that leaves a gain error of
    20 alpha log10(d/b) = -0.92 alpha dB at the band centre with the product on
    [wb, wh] (as in FOMCON's ``new_fod``), twice that with the product on the
    widened band.  With the normalization used here the centre magnitude is
    exact up to |R(j sqrt(wb wh))| - 1 (below 4e-6 dB for the default band).
    """
    alpha = _check_alpha(alpha)
    OustaloupSettings(wb=wb, wh=wh, N=N, method=method, b=b, d=d)  # validates the rest
    wb, wh, N = float(wb), float(wh), int(N)
    if alpha == 0.0:
        return np.zeros(0), np.zeros(0), 1.0

    if method == "oustaloup":
        zero_w, pole_w = _oustaloup_roots(alpha, wb, wh, N)
        zeros, poles, gain = -zero_w, -pole_w, wh**alpha
    else:
        a = alpha if alpha > 0 else 1.0 + alpha  # order of the refined differentiator
        b, d = float(b), float(d)
        wb_r, wh_r = d * wb / b, b * wh / d
        zero_w, pole_w = _oustaloup_roots(a, wb_r, wh_r, N)
        quad = _quadratic_roots(d * (1.0 - a), b * wh, d * a * wb * wh)
        # d s^2 + b wh s = d s (s + wh_r); for alpha < 0 the factor s cancels 1/s.
        extra_zeros = [0.0, -wh_r] if alpha > 0 else [-wh_r]
        zeros = np.concatenate([-zero_w, extra_zeros])
        poles = np.concatenate([-pole_w, quad])
        gain = wh_r**a / (1.0 - a)
    zeros = zeros[np.argsort(np.abs(zeros))]
    poles = poles[np.argsort(np.abs(poles))]
    return zeros, poles, float(gain)


def zpk_frequency_response(zeros, poles, gain, omega) -> np.ndarray:
    """Exact frequency response G(j omega) of a zero-pole-gain model.

    Evaluates k prod(j omega - z) / prod(j omega - p) factor by factor, pairing
    zeros with poles so that no partial product overflows.

    Parameters
    ----------
    zeros, poles : array_like
        s-plane zeros and poles.
    gain : float
        Gain k.
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex, shape of ``omega``
    """
    zeros = np.asarray(zeros, dtype=complex).ravel()
    poles = np.asarray(poles, dtype=complex).ravel()
    omega = np.asarray(omega, dtype=float)
    s = 1j * omega[..., np.newaxis]
    n = min(zeros.size, poles.size)
    out = np.prod((s - zeros[:n]) / (s - poles[:n]), axis=-1)
    out = out * np.prod(s - zeros[n:], axis=-1) / np.prod(s - poles[n:], axis=-1)
    return gain * out


# ----------------------------------------------------------------------------- realization
def _check_distinct(poles) -> None:
    mags = np.abs(poles)
    scale = np.maximum(mags[:, None], mags[None, :])
    gaps = np.abs(poles[:, None] - poles[None, :]) + np.eye(poles.size) * scale
    if np.any(gaps < _POLE_GAP * np.maximum(scale, 1e-300)):
        raise InputError(
            "the filter has (nearly) coincident poles, which this realization cannot "
            "represent; change b or d slightly"
        )


def _residues(zeros, poles, gain):
    """Residues r_k and direct term D of G(s) = D + sum r_k / (s - p_k) (the poles checked
    distinct and real; the model proper).

    Each residue is a product of zero-to-pole over pole-to-pole ratios taken
    pairwise in order of magnitude, so no partial product overflows.
    """
    _check_distinct(poles)
    n = poles.size
    resid = np.empty(n)
    for k in range(n):
        num = poles[k] - zeros
        den = np.delete(poles[k] - poles, k)
        m = min(num.size, den.size)
        resid[k] = gain * np.prod(num[:m] / den[:m]) * np.prod(num[m:]) / np.prod(den[m:])
    return resid, (gain if zeros.size == poles.size else 0.0)


def _modal(zeros, poles, gain):
    """Balanced diagonal realization: A = diag(p), B_k = sqrt|r_k|, C_k = sign(r_k) sqrt|r_k|."""
    resid, D = _residues(zeros, poles, gain)
    root = np.sqrt(np.abs(resid))
    return (np.diag(poles), root[:, None], (np.sign(resid) * root)[None, :],
            np.array([[D]], dtype=float))


def _cascade(zeros, poles, gain):
    """Cascade of first-order sections, fastest first, states at signal level.

    Section i (pole p_i < 0) maps its input v_i to v_{i+1} through the state
    x_i' = p_i x_i + |p_i| v_i (a unit-DC-gain low-pass of v_i):
    v_{i+1} = v_i - (1 - z_i/p_i) x_i realizes (s - z_i)/(s - p_i), and, for the
    poles left without a zero (the fastest), v_{i+1} = x_i realizes
    |p_i|/(s - p_i).  The output is gain' v_{n+1}.  Zeros are paired with poles
    in order of magnitude.
    """
    n = poles.size
    P = poles[np.argsort(-np.abs(poles))]
    Z = zeros[np.argsort(-np.abs(zeros))]
    extra = n - zeros.size
    k = gain / np.prod(np.abs(P[:extra]))
    # v_i = coef_u[i] u + coef_x[i] @ x
    A = np.diag(P)
    B = np.zeros(n)
    coef_u = 1.0
    coef_x = np.zeros(n)
    for i in range(n):
        B[i] = abs(P[i]) * coef_u
        A[i, :i] = abs(P[i]) * coef_x[:i]
        if i < extra:  # strictly proper section: v_{i+1} = x_i
            coef_u = 0.0
            coef_x = np.zeros(n)
            coef_x[i] = 1.0
        else:  # v_{i+1} = v_i - (1 - z/p) x_i
            coef_x[i] = -(1.0 - Z[i - extra] / P[i])
    return A, B[:, None], (k * coef_x)[None, :], np.array([[k * coef_u]])


def _realize(zeros, poles, gain, form):
    """``(A, B, C, D)`` of a proper filter (no poles: the static gain) in ``form``."""
    return _cascade(zeros, poles, gain) if form == "cascade" else _modal(zeros, poles, gain)


def oustaloup(
    alpha: float,
    wb: float = 1e-3,
    wh: float = 1e3,
    N: int = 5,
    *,
    method: str = "oustaloup",
    b: float = 10.0,
    d: float = 9.0,
    form: str = "cascade",
    name: str | None = None,
    input: str = "u",
    output: str = "y",
) -> ct.StateSpace:
    """SISO python-control block approximating s^alpha (D^alpha) on [wb, wh].

    Parameters
    ----------
    alpha, wb, wh, N, method, b, d
        As in :func:`oustaloup_zpk`: order -1 < alpha < 1, band [rad/s],
        order N (2N+1 poles; 2N+3 for ``"refined"``), method and the refined
        filter's constants.
    form : {"cascade", "modal"}
        State-space form (both real, same poles on the diagonal of A):

        * ``"cascade"`` (default): first-order sections, fastest first; state
          i is a unit-DC-gain low-pass of the section's input,
          x_i' = p_i x_i + |p_i| v_i, and the section passes on
          v_{i+1} = v_i - (1 - z_i/p_i) x_i.  A is lower triangular, the states
          are at the level of the signal, the output row is scaled by the gain.
        * ``"modal"``: A = diag(poles), B_k = sqrt|r_k|, C_k = sign(r_k)
          sqrt|r_k| for the residues r_k (G = D + sum r_k / (s - p_k)).
    name : str, optional
        System name (python-control generates one if omitted).
    input, output : str
        Signal names, for connection by name in ``control.interconnect``.

    Returns
    -------
    control.StateSpace
        States ``x[0]``, ...; ``D`` is the high-frequency gain (wh^alpha for
        ``"oustaloup"``).  The attributes ``fractional_order``,
        ``oustaloup_settings`` and ``zpk`` record what built the block.
        ``alpha = 0`` gives a static gain 1 without states.

    Raises
    ------
    ValueError
        On invalid alpha, band, N, method, b, d or form (see :func:`oustaloup_zpk`).

    Notes
    -----
    Where |G(j w)| << |D| (low frequencies of a differentiator) the output
    D u + C x is a difference of nearly equal terms in every realization, so
    the frequency response cannot be better than about eps |D| / |G(j w)|
    relative.  The cascade reaches that bound (about 2 eps |D| / |G|: at most
    1.6e-10 for Oustaloup's filter with -0.95 <= alpha <= 0.95, N <= 10 on
    [1e-3, 1e3]; 3.9e-9 for the refined filter, whose |D| is 22 times larger);
    the modal form, whose residues carry the cancellation, is 1.3-3.5 times
    worse (``docs/fractional.md``).  The high-frequency
    gain |D| (about 700 for alpha = 0.95, wh = 1e3) passes steps and noise
    straight through, and the fastest pole (about wh) sets the stiffness of
    any simulation that contains the block.

    Examples
    --------
    >>> G = oustaloup(0.5, input="e", output="De")
    >>> bool(abs(abs(G(1j)) - 1.0) < 1e-3)
    True
    """
    zeros, poles, gain = oustaloup_zpk(alpha, wb, wh, N, method=method, b=b, d=d)
    settings = OustaloupSettings(wb=wb, wh=wh, N=N, method=method, b=b, d=d, form=form)
    A, B, C, D = _realize(zeros, poles, gain, form)
    sys = ct.ss(A, B, C, D, inputs=[input], outputs=[output], name=name)  # states x[0], ...
    sys.fractional_order = float(alpha)
    sys.oustaloup_settings = settings
    sys.zpk = (zeros, poles, gain)
    return sys


def oustaloup_bank(
    specs: Sequence[tuple[str, str, float]],
    wb: float = 1e-3,
    wh: float = 1e3,
    N: int = 5,
    *,
    method: str = "oustaloup",
    b: float = 10.0,
    d: float = 9.0,
    form: str = "cascade",
    name: str | None = None,
) -> ct.StateSpace:
    """Several Oustaloup filters in one block-diagonal MIMO ``StateSpace``.

    Parameters
    ----------
    specs : sequence of (input, output, alpha)
        One filter per entry: output signal ``output`` = D^alpha of input
        signal ``input``.  Output names must be unique and differ from every
        input name; filters that share an input name share one input of the
        bank.  Example: ``[("e1", "De1", 0.95), ("e1", "Ie1", -0.05)]``.
    wb, wh, N, method, b, d, form
        Common settings of all filters (see :func:`oustaloup_zpk` and
        :func:`oustaloup`).
    name : str, optional
        System name.

    Returns
    -------
    control.StateSpace
        Inputs in order of first appearance in ``specs``, outputs in the order
        of ``specs``; states ``{output}[k]``.  Its transfer matrix has the
        filter of each spec at (output, input) and zeros elsewhere.  The
        attributes ``specs`` and ``oustaloup_settings`` record what built it.

    Raises
    ------
    ValueError
        On an empty or malformed ``specs``, duplicate outputs, an output named
        like an input, or invalid filter settings.
    """
    if isinstance(specs, (str, bytes)) or not isinstance(specs, Sequence) or not specs:
        raise InputError(
            f"specs = {specs!r} is invalid: must be a non-empty sequence of "
            f"(input, output, alpha) tuples"
        )
    parsed = []
    for i, spec in enumerate(specs):
        if not (isinstance(spec, Sequence) and not isinstance(spec, str) and len(spec) == 3
                and isinstance(spec[0], str) and isinstance(spec[1], str)):
            raise InputError(
                f"specs[{i}] = {spec!r} is invalid: must be an (input, output, alpha) "
                f"tuple with string signal names"
            )
        parsed.append((spec[0], spec[1], _check_alpha(spec[2])))
    outputs = [s[1] for s in parsed]
    inputs = list(dict.fromkeys(s[0] for s in parsed))
    dup = sorted({o for o in outputs if outputs.count(o) > 1})
    if dup:
        raise InputError(f"specs: output names must be unique, repeated: {', '.join(dup)}")
    clash = sorted(set(outputs) & set(inputs))
    if clash:
        raise InputError(f"specs: names used both as input and output: {', '.join(clash)}")

    from scipy.linalg import block_diag

    settings = OustaloupSettings(wb=wb, wh=wh, N=N, method=method, b=b, d=d, form=form)
    blocks = [_realize(*settings.zpk(a), form) for _, _, a in parsed]
    # block-diagonal in the specs; the rows of ``share`` route each spec's input column
    A, B, C, D = (block_diag(*(blk[i] for blk in blocks)) for i in range(4))
    share = np.eye(len(inputs))[[inputs.index(inp) for inp, _, _ in parsed]]
    states = [f"{out}[{k}]" for (_, out, _), blk in zip(parsed, blocks, strict=True)
              for k in range(blk[0].shape[0])]
    sys = ct.ss(A, B @ share, C, D @ share, inputs=inputs, outputs=outputs, states=states,
                name=name)
    sys.specs = tuple(parsed)
    sys.oustaloup_settings = settings
    return sys
