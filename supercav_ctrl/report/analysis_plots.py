"""Analysis plots: an Oustaloup filter against the ideal operator, and the bifurcation
diagram (matplotlib imported only when called).

* :func:`plot_bode_vs_ideal`: a filter's Bode diagram against (j omega)^alpha, with
  the magnitude and phase errors;
* :func:`plot_bifurcation`: the paper's Fig. 2 style diagram of a
  :class:`~supercav_ctrl.BifurcationResult` (what ``BifurcationResult.plot`` draws).

Both draw on given axes and return their artists; given none, they create their
figure through pyplot, so that a notebook shows it (the artists' ``figure`` is it).
They never call ``show()``.  Both are importable from :mod:`.plotting`
(``sc.plotting``) too.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_bode_vs_ideal", "plot_bifurcation"]


# ----------------------------------------------------------------------------- fractional
#: The y labels of the four panels of :func:`plot_bode_vs_ideal`.
_BODE_LABELS = ("magnitude [dB]", "phase [deg]", "magnitude error [dB]", "phase error [deg]")


def _fit_ylim(ax, lo, hi):
    peak = 0.0
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        peak = max(peak, float(np.abs(y[(x >= lo) & (x <= hi)]).max(initial=0.0)))
    if peak > 0:
        ax.set_ylim(-1.25 * peak, 1.25 * peak)


def plot_bode_vs_ideal(
    sys,
    alpha: float,
    omega=None,
    *,
    axes=None,
    label: str | None = None,
    band: tuple[float, float] | None = None,
    ideal: bool = True,
    **line_kwargs,
):
    """Bode diagram of a filter against the ideal (j omega)^alpha, with the errors.

    Also importable as ``supercav_ctrl.plotting.plot_bode_vs_ideal``.

    Parameters
    ----------
    sys : control.LTI or (zeros, poles, gain)
        SISO filter (for example from :func:`~supercav_ctrl.oustaloup`) or its zpk triple.
    alpha : float
        Order of the ideal operator.
    omega : array_like, optional
        Frequencies [rad/s]; default: two decades beyond the filter's band
        (``sys.oustaloup_settings``) or beyond ``band``, else 1e-4..1e4.
    axes : sequence of 4 matplotlib Axes, optional
        Magnitude [dB], phase [deg], magnitude error [dB] and phase error [deg]
        panels; if omitted, a new figure through pyplot (a notebook shows it;
        ``lines[0].figure`` is it).
    label : str, optional
        Legend label of the filter's lines.
    band : (wb, wh), optional
        Band edges to mark with dotted vertical lines (default: the filter's;
        ``()`` marks none).  When given, the error panels are zoomed on the
        inner band [10 wb, wh/10] (taking every line already on them into account).
    ideal : bool
        Also draw the ideal response (black dashed) on the first two panels.
    **line_kwargs
        Passed to ``Axes.semilogx`` for the filter's lines.

    Returns
    -------
    list of matplotlib.lines.Line2D
        The filter's four lines (magnitude, phase, magnitude error, phase error).
    """
    from ..fractional import ideal_comparison

    c = ideal_comparison(sys, alpha, omega, band=band)
    omega, G, band = c["omega"], c["response"], c["band"]
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(4, 1, sharex=True, figsize=(7, 9), layout="constrained")
    ax_m, ax_p, ax_em, ax_ep = axes
    curves = (20 * np.log10(np.abs(G)), np.degrees(np.angle(G)), c["magnitude_error"],
              c["phase_error"])
    lines = [ax.semilogx(omega, y, label=label, **line_kwargs)[0]
             for ax, y in zip(axes, curves, strict=True)]
    if ideal:
        ideal_label = f"ideal (j\u03c9)^{alpha:g}"
        ax_m.semilogx(omega, 20 * alpha * np.log10(omega), "k--", lw=1, label=ideal_label)
        ax_p.semilogx(omega, np.full_like(omega, 90.0 * alpha), "k--", lw=1, label=ideal_label)
    if band and 10.0 * band[0] < band[1] / 10.0:  # zoom the error panels on the inner band
        for ax in (ax_em, ax_ep):  # (all lines drawn so far; the band's edges lie outside it)
            _fit_ylim(ax, 10.0 * band[0], band[1] / 10.0)
    for ax, ylabel in zip(axes, _BODE_LABELS, strict=True):
        for edge in band or ():
            ax.axvline(edge, color="0.6", ls=":", lw=1)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    ax_ep.set_xlabel("frequency \u03c9 [rad/s]")
    return lines


# ----------------------------------------------------------------------------- bifurcation
def plot_bifurcation(result, axes=None, *, label: str | None = None, paper_band=(25.0, 27.0)):
    """Fig. 2 style: w extrema against mass, with eigenvalues, Floquet moduli and counts.

    ``result``: a :class:`~supercav_ctrl.BifurcationResult`; ``axes``: two or three
    matplotlib axes (created, three, through pyplot if None: a notebook shows them).

    1. w after the transient: equilibria (black dots), extrema of periodic
       (red dots) and other (blue) motions, and the extrema of the periodic
       orbit on the basin edge (red circles: open if unstable, filled if
       stable); diverged runs marked by a grey x along the top; the planing
       onset dotted.
    2. max Re(eigenvalue) at the equilibrium (black) and the largest
       nontrivial |Floquet multiplier| of the orbits found (red, log scale).
    3. Outcome of the initial conditions per mass (bars) and the critical
       initial heave velocity ``edge_w0`` (line, right axis).

    The paper's recommended range (25-27 kg) is shaded and the nominal mass
    dashed.  Returns the artists (their ``figure`` is the figure).
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1.4], figsize=(7, 8),
                               layout="constrained")
    ax1, ax2 = axes[0], axes[1]
    arts = []
    styles = {"equilibrium": dict(color="k", marker=".", s=6),
              "periodic": dict(color="C3", marker=".", s=8),
              "other": dict(color="C0", marker=".", s=3)}
    found = [o for o in result.orbits if o["orbit_found"]]
    orbit_w = [(o["mass_kg"], float(v), bool(o["stable"])) for o in found
               for v in o["w_extrema"].split(";")]
    groups = [(kind, [(e["mass_kg"], e["w"]) for e in result.extrema
                      if e["classification"] == kind], st) for kind, st in styles.items()]
    groups += [(f"{'stable' if stable else 'unstable'} periodic orbit (edge)",
                [(m, w) for m, w, s in orbit_w if s == stable],
                dict(s=14, marker="o", edgecolors="C3", facecolors="C3" if stable else "none"))
               for stable in (False, True)]
    div = sorted({r["mass_kg"] for r in result.runs if r["classification"] == "diverged"})
    groups.append(("diverged (some ICs)", [(m, 0.97) for m in div],  # along the top
                   dict(marker="x", color="0.5", transform=ax1.get_xaxis_transform(),
                        clip_on=False)))
    for name, pts, st in groups:
        if pts:
            m, w = np.array(pts).T
            arts.append(ax1.scatter(m, w, label=name, **st))
    onset = result.equilibria[0]["planing_onset"] if result.equilibria else math.nan
    w_all = [abs(e["w"]) for e in result.extrema] + [abs(w) for _, w, _ in orbit_w]
    if w_all and max(w_all) > 0.5 * onset:
        for sgn in (1, -1):
            ax1.axhline(sgn * onset, color="C1", lw=0.8, ls=":")
        ax1.text(0.99, -onset, "planing onset |w_c| ", color="C1", fontsize="x-small",
                 ha="right", va="top", transform=ax1.get_yaxis_transform())
    lo, hi = float(result.masses.min()), float(result.masses.max())
    pad = 0.03 * (hi - lo) if hi > lo else 0.5
    for ax in axes:
        if paper_band and paper_band[1] >= lo and paper_band[0] <= hi:
            ax.axvspan(*paper_band, color="C2", alpha=0.12, lw=0)
        if lo <= result.nominal_mass <= hi:
            ax.axvline(result.nominal_mass, color="0.6", lw=0.8, ls="--")
        ax.set_xlim(lo - pad, hi + pad)
    ax1.set_ylabel("w after the transient [m/s]")
    ax1.set_title(label or f"gain set {result.gain_set!r}", fontsize="small")
    ax1.legend(fontsize="x-small", loc="best")
    m = [e["mass_kg"] for e in result.equilibria]
    re = [e["max_real_eig"] for e in result.equilibria]
    arts += ax2.plot(m, re, "k.-", lw=1, label="max Re(eig) at equilibrium")
    ax2.axhline(0.0, color="0.3", lw=0.6)
    finite = [v for v in re if math.isfinite(v)]
    if finite and max(finite) > 0 and max(finite) - min(finite) > 50:
        ax2.set_yscale("symlog", linthresh=1.0)
    ax2.set_ylabel("max Re(eigenvalue) [1/s]")
    fl = [(o["mass_kg"], o["floquet_max_nontrivial"]) for o in found] + [
        (r["mass_kg"], r["floquet_max_nontrivial"]) for r in result.runs
        if r["orbit_converged"]]
    if fl:
        tw = ax2.twinx()
        mm, mu = np.array(fl).T
        arts += tw.plot(mm, mu, "o", color="C3", ms=3, mfc="none",
                        label="max nontrivial |Floquet multiplier|")
        tw.axhline(1.0, color="C3", lw=0.6, ls=":")
        tw.set_yscale("log")
        tw.set_ylabel("|Floquet multiplier| (orbits)", color="C3")
        tw.legend(fontsize="x-small", loc="lower right")
    ax2.legend(fontsize="x-small", loc="upper left")
    if len(axes) > 2:
        ax3 = axes[2]
        rows = result.summary()
        m = np.array([r["mass_kg"] for r in rows])
        width = 0.8 * (np.min(np.diff(m)) if m.size > 1 else 1.0)
        bottom = np.zeros(m.size)
        colors = {"equilibrium": "k", "periodic": "C3", "other": "C0", "diverged": "0.6"}
        for kind, color in colors.items():
            n = np.array([r[f"n_{kind}"] for r in rows], dtype=float)
            if n.any():
                arts.append(ax3.bar(m, n, width, bottom=bottom, color=color, label=kind))
            bottom += n
        ax3.set_ylabel("initial conditions")
        ax3.legend(fontsize="x-small", loc="lower left")
        edge = [(o["mass_kg"], o["edge_w0"]) for o in result.orbits
                if math.isfinite(o["edge_w0"])]
        if edge:
            tw3 = ax3.twinx()
            em, ew = np.array(edge).T
            arts += tw3.plot(em, ew, "-", color="C1", lw=1.2)
            tw3.set_ylabel("edge w0 [m/s]", color="C1")
    axes[-1].set_xlabel("total vehicle mass [kg]")
    return arts
