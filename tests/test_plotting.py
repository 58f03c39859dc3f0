"""Figures: what they show (axes, labels, lines equal to the data), not only that they draw."""

import matplotlib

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
