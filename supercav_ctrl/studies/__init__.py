"""Studies on the closed loop: runs and metrics, the paper's experiments, sweeps, tuning,
robustness, bifurcation, feasibility.

* :mod:`.metrics` -- the performance criteria, from a recorded trajectory;
* :mod:`.runs` -- :func:`simulate` (either engine) and :func:`run` (every metric);
* :mod:`.design` -- the names a study may vary, and how each reaches the loop;
* :mod:`.experiments` -- the paper's runs, Table 1 and the five requirements;
* :mod:`.sweep`, :mod:`.tune` -- grids and optimization on the compiled loop;
* :mod:`.uncertainty`, :mod:`.robust` -- the uncertainty box, its sampling and
  interval statistics; Monte Carlo and the worst case over an uncertain vehicle;
* :mod:`.dynamics`, :mod:`.invariant_sets`, :mod:`.bifurcation` -- generic
  dynamics (flows, motion classes; equilibria, periodic orbits, basin edges), and
  the study against mass;
* :mod:`.feasibility` -- time-optimal manoeuvres under the deflection limits.
"""
