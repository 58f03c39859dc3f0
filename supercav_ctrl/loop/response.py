"""A run of a closed loop: python-control's ``TimeResponseData`` that plots its key signals.

:func:`~supercav_ctrl.simulate` returns a :class:`LoopResponse` on every engine.
It is a ``ct.TimeResponseData`` in every respect (``time``, ``outputs``,
``states`` by label, ``to_pandas()``, ``ct.time_response_plot``); only
:meth:`LoopResponse.plot` differs: a loop has no inputs (the scenario drives
it) and about 25 outputs, so python-control's one panel per output is
replaced by the loop's key signals grouped, with units.
"""

from __future__ import annotations

import control as ct

__all__ = ["LoopResponse"]


class LoopResponse(ct.TimeResponseData):
    """The response of a closed loop on a scenario, from :func:`~supercav_ctrl.simulate`.

    A ``control.TimeResponseData`` (built as one, by :func:`~supercav_ctrl.simulate`)
    with no inputs, the loop's states and its outputs (``z, w, theta, q,
    planing_force, delta_e, delta_c, delta_e_cmd, delta_c_cmd``, the
    controller's other outputs, the reference and the environment signals).

    Attributes
    ----------
    numerics : dict
        How the run was computed: engine, solver, tolerances, switching,
        boundary layer, sample time, Oustaloup settings, calls, wall time.
    scenario : Scenario
        The scenario flown.
    vehicle_params : VehicleParams
        The vehicle flown (with the run's ``params`` overrides).
    variant : str
        The plant's model variant.
    """

    def plot(self, signals=None, *, ax=None, label: str | None = None, title=None,
             **kwargs):
        """The loop's key signals, grouped, through python-control's ``time_response_plot``.

        Parameters
        ----------
        signals : list, optional
            Panels to draw.  Default: depth ``z`` with the reference ``z_ref``
            and the command ``z_cmd``; pitch ``theta`` with ``theta_ref``;
            ``w``; ``q``; the fin ``delta_e`` and the cavitator ``delta_c``
            with their commands; the planing force; and the payload change
            and disturbance when the scenario has them.  A name picks its
            panel (``"delta_e"``: the fin with its command), a tuple of names
            is one panel (``("s1", "s2")``).
        ax : array of matplotlib Axes, optional
            Draw on these (the ``axes`` of an earlier plot, to overlay a second
            response).  By default, python-control's rule: the current figure
            if it holds the same panels, else a new figure (through pyplot, so
            that a notebook shows it).
        label : str, optional
            Name of this response in legends (default: the controller's name).
        title : str or False, optional
            Figure title (default: the controller and the scenario); False: none.
        **kwargs
            Line properties of this response's signals (``linewidth``, ``color``, ...).

        Returns
        -------
        control.ControlPlot
            ``lines`` (array of lists of ``Line2D``, one entry per panel),
            ``axes`` and ``figure``.  Angles are in degrees; every panel's
            y label names the signal and its unit.
        """
        from ..report.plotting import plot_loop_response

        return plot_loop_response(self, signals, ax=ax, label=label, title=title, **kwargs)

