"""Figures: what they show (axes, labels, lines equal to the data), not only that they draw."""

import control as ct
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl.report.plotting import numerics_caption

matplotlib.use("Agg")


def test_caption_names_the_oustaloup_filters_once():
    numerics = sc.simulate(sc.closed_loop(sc.afosmc()), sc.scenarios.step(duration=0.2),
                           engine="casadi").numerics
    text = numerics_caption(numerics)
    assert "Oustaloup N = 5 on [0.001, 1000] rad/s" in text
    assert "oustaloup" not in text and "modal" not in text  # the controllers' default form
    refined = dict(numerics["oustaloup"], method="refined", form="cascade")
    text = numerics_caption(dict(numerics, oustaloup=refined))
    assert "refined Oustaloup (b = 10, d = 9) N = 5 on [0.001, 1000] rad/s, cascade form" in text


@pytest.fixture(scope="module")
def runs():
    """Two short runs (casadi) of each controller on the payload scenario, and the scenario."""
    scen = sc.scenarios.mass_change(duration=2.0)
    resp = {name: sc.simulate(sc.closed_loop(make()), scen, engine="casadi")
            for name, make in (("afosmc", sc.afosmc), ("stwsmc", sc.stwsmc))}
    return scen, resp


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


STEP_PANELS = ["depth z [m]", "pitch θ [deg]", "heave velocity w [m/s]", "pitch rate q [deg/s]",
               "fin δe [deg]", "cavitator δc [deg]", "planing force Fp [N]"]


def visible(fig):
    return [a for a in fig.axes if a.get_visible()]


@pytest.mark.parametrize("engine", ["casadi", "python-control", "python-control-compiled"])
def test_a_response_from_simulate_plots_its_key_signals(engine):
    loop = sc.closed_loop(sc.afosmc())
    resp = sc.simulate(loop, sc.scenarios.step(duration=0.3), engine=engine)
    assert isinstance(resp, ct.TimeResponseData) and isinstance(resp, sc.LoopResponse)
    assert resp.plot_inputs is False and resp.ninputs == 0  # ct.time_response_plot works too
    cplt = resp.plot()
    assert isinstance(cplt, ct.ControlPlot)
    fig = cplt.figure
    assert fig.number in plt.get_fignums()  # through pyplot: a notebook shows it
    assert [a.get_ylabel() for a in visible(fig)] == STEP_PANELS
    assert fig.get_suptitle() == "afosmc on step"
    depth = cplt.axes[0, 0]
    z, z_ref = depth.get_lines()[:2]  # z_cmd of the raw step is z_ref: drawn once
    np.testing.assert_array_equal(z.get_ydata(), resp.outputs[resp.output_labels.index("z")])
    np.testing.assert_array_equal(z_ref.get_ydata(),
                                  resp.outputs[resp.output_labels.index("z_ref")])
    assert len(depth.get_lines()) == 2 and depth.yaxis_inverted()
    assert [t.get_text() for t in depth.get_legend().get_texts()] == ["z", "reference z_ref"]
    fin = cplt.axes[2, 0]  # degrees, with the command
    i = resp.output_labels.index("delta_e")
    np.testing.assert_allclose(fin.get_lines()[0].get_ydata(), np.degrees(resp.outputs[i]))
    assert [t.get_text() for t in fin.get_legend().get_texts()] == ["δe", "command δe_cmd"]
    assert cplt.axes[1, 0].get_legend() is None  # one line: the y label says it all
    assert [a.get_xlabel() for a in visible(fig)].count("time [s]") == 2


def test_responses_overlay_and_panels_follow_the_scenario(runs):
    scen, resp = runs
    first = resp["afosmc"].plot()
    assert [a.get_ylabel() for a in visible(first.figure)] == [*STEP_PANELS,
                                                               "payload change [kg]"]
    second = resp["stwsmc"].plot()  # python-control's rule: the same panels, the same figure
    assert second.figure is first.figure
    assert first.figure.get_suptitle() == "afosmc, stwsmc on mass_change"
    w = first.axes[1, 0]
    assert [t.get_text() for t in w.get_legend().get_texts()] == ["afosmc", "stwsmc"]
    assert [line.get_color() for line in w.get_lines()] == ["C0", "C1"]
    assert len(first.axes[0, 0].get_lines()) == 3  # z twice, the shared reference once
    fin = first.axes[2, 0]  # each controller's command in its colour, dashed
    assert [(line.get_color(), line.get_linestyle()) for line in fin.get_lines()] == [
        ("C0", "-"), ("C0", "--"), ("C1", "-"), ("C1", "--")]
    picked = resp["afosmc"].plot(["z", ("s1", "s2")], ax=plt.subplots(2, 1)[1])
    assert [a.get_ylabel() for a in picked.axes.ravel()] == ["depth z [m]", "s1 [m/s]"]
    assert len(picked.axes[1, 0].get_lines()) == 2
    with pytest.raises(ValueError, match="'sonar' is not a signal of the response"):
        resp["afosmc"].plot(["sonar"])


def test_plot_response_is_the_paper_style_figure_of_any_response(runs):
    scen, resp = runs
    fig = sc.plotting.plot_response(resp["afosmc"])
    assert fig.number in plt.get_fignums()
    assert [a.get_ylabel() for a in visible(fig)] == [*STEP_PANELS, "payload change [kg]"]
    assert "Oustaloup N = 5 on [0.001, 1000] rad/s" in fig.texts[0].get_text()
    both = sc.plotting.plot_response({"AFOSMC": resp["afosmc"], "STWSMC": resp["stwsmc"]},
                                     ["z", "delta_e"], window=(0.5, 1.5))
    ax = visible(both)[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["AFOSMC", "STWSMC", "command"]
    assert ax.get_lines()[0].get_xdata()[0] >= 0.5 and ax.get_lines()[0].get_xdata()[-1] <= 1.5
    caption = both.texts[0].get_text().splitlines()  # the numerics differ: one line each
    assert caption[0].startswith("AFOSMC: ") and caption[1].startswith("STWSMC: ")
    result = sc.run("stwsmc", sc.scenarios.step(duration=0.5), engine="casadi")
    fig = sc.plotting.plot_response(result, ["z"])  # a RunResult, labelled by its label
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["stwsmc/step",
                                                                           "command"]


def test_payload_figure_shows_the_schedule(runs, monkeypatch, tmp_path):
    """Fig. 8 (control actions under payload changes) gets the payload panel, and the
    panel's line is the scenario's schedule, kg against s."""
    from supercav_ctrl.report import plotting

    scen, resp = runs
    closed = []
    monkeypatch.setattr(plt, "close", closed.append)
    sig = {k: sc.metrics.signals(r) for k, r in resp.items()}
    assert plotting.figure_paper(8, sig, resp["afosmc"].numerics, tmp_path / "fig8.png",
                                 scenario=scen) == tmp_path / "fig8.png"
    assert (tmp_path / "fig8.png").stat().st_size > 10_000
    fig = closed[0]
    payload = visible(fig)[2]
    assert payload.get_ylabel() == "payload change [kg]"
    (line,) = payload.get_lines()
    times = [t for t, _ in scen.mass_schedule]
    values = [dm for _, dm in scen.mass_schedule]
    np.testing.assert_array_equal(line.get_xdata(), [0.0, *times, scen.duration])
    np.testing.assert_array_equal(line.get_ydata(), [0.0, *values, values[-1]])
    assert line.get_drawstyle() == "steps-post" and line.get_label() == "payload schedule"
    # the loop's recorded payload change follows the same schedule
    rec = sig["afosmc"]
    k = np.searchsorted(line.get_xdata(), rec["time"], side="right") - 1
    np.testing.assert_array_equal(rec["mass_change"], line.get_ydata()[k])


def test_figures_made_without_axes_are_pyplot_figures_a_notebook_shows():
    """Given no axes, every plotting function draws on a figure pyplot manages (an inline
    backend shows it; notebook 2's Bode figure was empty), and its result leads to it."""
    from supercav_ctrl import fractional
    from supercav_ctrl.report import analysis_plots, plotting, study_figures

    assert not hasattr(fractional, "plot_bode_vs_ideal")  # figures are drawn in report only
    for module in (analysis_plots, study_figures):  # sc.plotting holds every figure
        assert all(getattr(sc.plotting, name) is getattr(module, name) for name in module.__all__)
    assert set(analysis_plots.__all__) | set(study_figures.__all__) <= set(plotting.__all__)
    lines = sc.plotting.plot_bode_vs_ideal(sc.oustaloup(0.95), 0.95, label="N = 5")
    fig = lines[0].figure
    assert plt.gcf() is fig and len(fig.axes) == 4
    assert [a.get_ylabel() for a in fig.axes] == ["magnitude [dB]", "phase [deg]",
                                                  "magnitude error [dB]", "phase error [deg]"]
    c = fractional.ideal_comparison(sc.oustaloup(0.95), 0.95)
    np.testing.assert_array_equal(lines[2].get_ydata(), c["magnitude_error"])
    bif = sc.bifurcation([20.0, 27.0], seeds=1, duration=2.0, transient=1.0,
                         edge_tracking=False)
    arts = bif.plot()
    assert arts[0].figure.number in plt.get_fignums() and len(arts[0].figure.axes) == 3
    rob = sc.robust("state-feedback", sc.scenarios.step(duration=1.0), ["mass_change=-3:3"],
                    samples=4, seed=0, progress=False)
    for ax in (study_figures.plot_robust_distribution(rob, "iae"),
               study_figures.plot_robust_scatter(rob, "iae", "mass_change")):
        assert ax.figure.number in plt.get_fignums() and ax.get_xlabel()
