"""The files of ``supercav-ctrl margins`` and ``supercav-ctrl chattering``: the margins at
each break (``margins.csv``), Bode and Nyquist figures of the loop transfers (``bode.png``,
``nyquist.png``), the describing-function table (``chattering.csv``), ``metadata.json``."""

from __future__ import annotations

from pathlib import Path

from ..runs.columns import table
from ..runs.files import metadata, write_json

__all__ = ["MARGINS", "CHATTERING", "write_margins", "write_chattering", "margin_figures"]


@table("margins", "margins.csv", "one break of the loop x operator (Oustaloup realization or "
       "the exact (j omega)^alpha)")
class MARGINS:
    controller: str
    loop: str
    """[text] where the loop is broken: delta_e (fin, the cavitator's loop closed), delta_c
    (cavitator), all (both surfaces at once: the 2x2 loop), z (the depth measurement)"""
    operator: str
    """[text] oustaloup (the filters as realized) or exact ((j omega)^alpha in their place)"""
    gain_margin_db: float
    """[dB] gain margin nearest 0 dB (negative: a gain reduction margin; inf: none)"""
    phase_crossover_rad_s: float
    """[rad/s] where the loci cross the negative real axis (nan: never)"""
    phase_margin_deg: float
    """[deg] phase margin of the smallest magnitude (inf: no gain crossover)"""
    crossover_rad_s: float
    """[rad/s] gain crossover of that phase margin"""
    delay_margin_s: float
    """[s] smallest delay on every broken channel that destabilizes the loop"""
    disk_margin: float
    """[-] balanced disk margin (skew 0)"""
    peak_sensitivity: float
    """[-] largest singular value of S = (I + L)^-1 on the grid"""
    peak_complementary: float
    """[-] largest singular value of T = L (I + L)^-1 on the grid"""
    max_real_pole: float
    """[1/s] largest real part of the linearized closed loop's poles"""
    simulated_delay_margin_s: float | None
    """[s] delay on both commands at which the nonlinear loop is lost (--verify; all only)"""
    delay_ratio: float | None
    """[-] simulated_delay_margin_s / delay_margin_s"""
    simulated_gain_margin_db: float | None
    """[dB] gain on both commands at which the nonlinear loop is lost (--verify; all only)"""
    gain_ratio: float | None
    """[-] simulated over predicted gain margin, as factors"""


@table("chattering", "chattering.csv", "one controller x servo bandwidth: the limit cycle of "
       "the ideal sign, predicted by describing functions and simulated")
class CHATTERING:
    controller: str
    bandwidth: float
    """[Hz] servo natural frequency"""
    rate: float
    """[rad/s] servo rate limit (nan: none)"""
    delay: float
    """[s] transport delay of both commands"""
    channel: int
    """[-] the channel predicted: 1 depth (s1), 2 pitch (s2)"""
    status: str
    predicted_frequency_rad_s: float
    """[rad/s] frequency of the harmonic balance (nan: none)"""
    simulated_frequency_rad_s: float
    """[rad/s] largest spectral peak of s over the last window"""
    ratio_frequency_rad_s: float
    """[-] simulated / predicted frequency"""
    predicted_s_amplitude: float
    """[m/s or rad/s] amplitude of s at the harmonic balance"""
    simulated_s_amplitude: float
    """[m/s or rad/s] half the peak-to-peak of s over the last window"""
    ratio_s_amplitude: float
    """[-] simulated / predicted amplitude of s"""
    predicted_fin_amplitude: float
    """[rad] fin amplitude, first harmonic through the linear part"""
    simulated_fin_amplitude: float
    """[rad] half the peak-to-peak of the fin over the last window"""
    ratio_fin_amplitude: float
    """[-] simulated / predicted fin amplitude"""


def margin_figures(lin, out, breaks=("delta_e", "delta_c", "z"), omega=None) -> list[str]:
    """``bode.png`` and ``nyquist.png`` of the loop transfers at the SISO ``breaks`` (the
    Oustaloup realization, and the exact operator dashed where the loop has one)."""
    import control as ct
    import matplotlib.pyplot as plt
    import numpy as np

    from ..studies.frequency import frequency_grid
    from .plotting import save_figure

    omega = frequency_grid(lin.loop, 600) if omega is None else omega
    exact = lin.fractional
    frds = [lin.response(w, omega) for w in breaks]
    ct.bode_plot(frds, label=list(breaks), title=f"loop transfers of {lin.loop.name}")
    if exact:
        ct.bode_plot([lin.response(w, omega, exact=True) for w in breaks],
                     linestyle="--", label=[f"{w}, exact" for w in breaks])
    save_figure(plt.gcf(), Path(out) / "bode.png", dpi=110)
    fig, ax = plt.subplots(figsize=(6.5, 6))
    for w, frd in zip(breaks, frds, strict=True):
        L = frd.frdata[0, 0]
        ax.plot(L.real, L.imag, label=w)
        ax.plot(L.real, -L.imag, color=ax.lines[-1].get_color(), alpha=0.3)
    theta = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(theta), np.sin(theta), "k:", lw=0.8)
    ax.plot([-1], [0], "r+", ms=12)
    ax.set(xlim=(-3, 1.5), ylim=(-2.5, 2.5), xlabel="Re L(jω)", ylabel="Im L(jω)",
           title="Nyquist (ω > 0 solid), unit circle dotted")
    ax.legend()
    save_figure(fig, Path(out) / "nyquist.png", dpi=110)
    return ["bode.png", "nyquist.png"]


def write_margins(out, rows, lin, *, command_line=None, inputs=None) -> list[str]:
    """Write ``margins.csv``, the figures and ``metadata.json``; returns the names."""
    out = Path(out)
    files = {MARGINS.name: MARGINS.write(out, rows)}
    figures = margin_figures(lin, out)
    write_json(out / "metadata.json", metadata(
        command="margins", command_line=command_line, inputs=inputs or {},
        equilibrium={"time": lin.time, "state": dict(zip(lin.loop.state_labels,
                                                         lin.state.tolist(), strict=True)),
                     "residual": lin.residual},
        hardware=lin.loop.hardware, scenario=lin.scenario.as_dict(), files=files,
        figures=figures))
    return [*files, *figures, "metadata.json"]


def write_chattering(out, rows, *, command_line=None, inputs=None) -> list[str]:
    """Write ``chattering.csv`` and ``metadata.json``; returns the names."""
    out = Path(out)
    files = {CHATTERING.name: CHATTERING.write(out, rows)}
    write_json(out / "metadata.json", metadata(command="chattering", command_line=command_line,
                                               inputs=inputs or {}, files=files))
    return [*files, "metadata.json"]
