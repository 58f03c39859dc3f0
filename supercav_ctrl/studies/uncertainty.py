"""The uncertainty box of a robust study: uncertain names, their sampling, the statistics.

What :func:`~supercav_ctrl.studies.robust.robust` draws from and judges with:

* :class:`Uncertain` -- one uncertain name (a
  :class:`~supercav_ctrl.studies.design.DesignSpace` name) and its distribution:
  uniform on ``[LO, HI]`` or normal truncated at ``MEAN +- 3 SD``
  (:data:`NORMAL_TRUNCATION`), with the box the worst case is searched in;
  :func:`parse_uncertain` reads the command-line form (``"NAME=LO:HI"``,
  ``"NAME=normal:MEAN:SD"``);
* :func:`draw` -- a seeded, scrambled quasi-Monte Carlo design (Sobol or Latin
  hypercube, :mod:`scipy.stats.qmc`) mapped through each distribution;
* :func:`judge` -- ``pass``/``fail``/``n/a`` of each requirement on one
  sample's result (a sample that did not finish fails every requirement);
* :func:`proportion_interval` -- the interval of a pass proportion
  (Clopper--Pearson or Wilson).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from ..model.errors import InputError, check_choice, parse_number
from ..runs.metrics import defined_on
from .design import INTEGER_AXES, DesignSpace
from .experiments import REQUIREMENTS, requirement_met

__all__ = ["Uncertain", "parse_uncertain", "draw", "proportion_interval", "judge",
           "DISTRIBUTIONS", "SAMPLERS", "INTERVALS", "NORMAL_TRUNCATION"]

#: Distributions of an uncertain name.
DISTRIBUTIONS = ("uniform", "normal")
#: Quasi-Monte Carlo designs of :func:`draw` (``scipy.stats.qmc``, scrambled, seeded).
SAMPLERS = ("sobol", "lhs")
#: 95 % intervals of a proportion (``scipy.stats.binomtest(...).proportion_ci``).
INTERVALS = ("clopper-pearson", "wilson")
#: A normal uncertain name is truncated at its mean +- this many standard deviations.
NORMAL_TRUNCATION = 3.0


@dataclasses.dataclass(frozen=True)
class Uncertain:
    """One uncertain name and its distribution.

    ``uniform``: ``a`` = LO, ``b`` = HI (LO < HI).  ``normal``: ``a`` = mean,
    ``b`` = standard deviation (> 0), truncated at ``a +- 3 b``.
    """

    name: str
    """A :class:`~supercav_ctrl.studies.design.DesignSpace` name (``vehicle.V``, ...)."""
    distribution: str = "uniform"
    """``"uniform"`` or ``"normal"`` (truncated at +-3 SD)."""
    a: float = 0.0
    """LO (uniform) or the mean (normal), in the name's unit."""
    b: float = 1.0
    """HI (uniform) or the standard deviation (normal), in the name's unit."""

    def __post_init__(self):
        check_choice(f"uncertain {self.name}: distribution", self.distribution, DISTRIBUTIONS)
        for field in ("a", "b"):
            v = getattr(self, field)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(v):
                raise InputError(f"uncertain {self.name}: {v!r} is not a finite number")
            object.__setattr__(self, field, float(v))
        if self.distribution == "uniform" and not self.a < self.b:
            raise InputError(f"uncertain {self.spec}: need LO < HI (got {self.a!r} >= "
                             f"{self.b!r})")
        if self.distribution == "normal" and not self.b > 0:
            raise InputError(f"uncertain {self.spec}: the standard deviation must be > 0 "
                             f"(got {self.b!r})")

    @property
    def box(self) -> tuple[float, float]:
        """The interval the samples lie in and the worst case is searched in."""
        if self.distribution == "uniform":
            return (self.a, self.b)
        return (self.a - NORMAL_TRUNCATION * self.b, self.a + NORMAL_TRUNCATION * self.b)

    @property
    def spec(self) -> str:
        """The command-line form, ``NAME=LO:HI`` or ``NAME=normal:MEAN:SD``."""
        if self.distribution == "uniform":
            return f"{self.name}={self.a!r}:{self.b!r}"
        return f"{self.name}=normal:{self.a!r}:{self.b!r}"

    def ppf(self, u) -> np.ndarray:
        """Values at probabilities ``u`` in [0, 1) (the inverse distribution function)."""
        u = np.asarray(u, dtype=float)
        if self.distribution == "uniform":
            return self.a + u * (self.b - self.a)
        from scipy.stats import truncnorm

        t = NORMAL_TRUNCATION
        return truncnorm.ppf(u, -t, t, loc=self.a, scale=self.b)

    def as_dict(self) -> dict:
        if self.distribution == "uniform":
            return {"distribution": "uniform", "low": self.a, "high": self.b}
        return {"distribution": "normal", "mean": self.a, "sd": self.b,
                "truncated_to": list(self.box)}


def parse_uncertain(spec: str, space: DesignSpace | None = None) -> Uncertain:
    """``"NAME=LO:HI"`` (uniform), ``"NAME=uniform:LO:HI"`` or ``"NAME=normal:MEAN:SD"``.

    With ``space`` the name is checked against its names.  Raises ``ValueError``
    (one line) for a malformed spec, an unknown name, LO >= HI or SD <= 0.
    """
    name, sep, body = (t.strip() for t in spec.partition("="))
    parts = [t.strip() for t in body.split(":")]
    dist = parts.pop(0).lower() if parts[0].lower() in DISTRIBUTIONS else "uniform"
    if not sep or len(parts) != 2 or not all(parts):
        raise InputError(f"uncertain {spec!r} must be NAME=LO:HI or NAME=normal:MEAN:SD")
    lo, hi = (parse_number(t, f"uncertain {spec!r}") for t in parts)  # finite: Uncertain's check
    unc = Uncertain(name, dist, lo, hi)
    if space is not None:
        _check_name(unc.name, space, spec)
    return unc


def _check_name(name: str, space: DesignSpace, spec: str) -> None:
    space.kind(name, f"uncertain {spec!r}")
    if name in INTEGER_AXES:
        raise InputError(f"uncertain {spec!r}: {name} takes integer values and cannot be an "
                         f"uncertain range; sweep it instead")


def check_uncertain(uncertain, space: DesignSpace) -> tuple[Uncertain, ...]:
    """The uncertain names of a robustness study as :class:`Uncertain` s: specs, ``{name:
    distribution}`` or :class:`Uncertain` s, each name checked against ``space`` and given once,
    and both corners of the box points of ``space`` (a value outside a field's or setting's
    range); an ``InputError`` naming the spec or the point otherwise."""
    if isinstance(uncertain, (str, Uncertain)):
        uncertain = [uncertain]
    if not uncertain:  # None, or no name
        raise InputError("robust: give at least one uncertain name (NAME=LO:HI)")
    items = []
    if isinstance(uncertain, Mapping):
        for name, dist in uncertain.items():
            if isinstance(dist, Uncertain):
                items.append(dist)
            elif isinstance(dist, str):
                items.append(parse_uncertain(f"{name}={dist}"))
            elif len(dist) == 3 and isinstance(dist[0], str):
                items.append(Uncertain(name, *dist))
            elif len(dist) == 2:
                items.append(Uncertain(name, "uniform", *dist))
            else:
                raise InputError(f"uncertain {name}: give (LO, HI) or ('normal', MEAN, SD)")
    else:
        for u in uncertain:
            items.append(u if isinstance(u, Uncertain) else parse_uncertain(u))
    names = [u.name for u in items]
    for u in items:
        _check_name(u.name, space, u.spec)
        if names.count(u.name) > 1:
            raise InputError(f"uncertain: {u.name!r} given twice")
    for side in (0, 1):
        space.point({u.name: u.box[side] for u in items})
    return tuple(items)


def draw(uncertain: Sequence[Uncertain], samples: int, seed: int,
         sampler: str = "sobol") -> np.ndarray:
    """``(samples, len(uncertain))`` values: a scrambled, seeded QMC design mapped through
    each name's distribution.

    ``"sobol"``: the first ``samples`` points of a scrambled Sobol sequence
    (its balance properties hold when ``samples`` is a power of 2); ``"lhs"``: a
    scrambled Latin hypercube.  The same seed gives the same values.
    """
    from scipy.stats import qmc

    check_choice("sampler", sampler, SAMPLERS)
    cls = qmc.Sobol if sampler == "sobol" else qmc.LatinHypercube
    try:
        design = cls(len(uncertain), scramble=True, rng=seed)
    except TypeError:  # scipy < 1.15 calls it seed
        design = cls(len(uncertain), scramble=True, seed=seed)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        u = design.random(samples)
    return np.column_stack([unc.ppf(u[:, j]) for j, unc in enumerate(uncertain)])


def proportion_interval(passed: int, n: int, confidence: float = 0.95,
                        interval: str = "clopper-pearson") -> tuple[float, float]:
    """Interval of a proportion ``passed / n`` at ``confidence`` (scipy's ``binomtest``):
    ``"clopper-pearson"`` (exact, conservative) or ``"wilson"`` (score)."""
    from scipy.stats import binomtest

    check_choice("interval", interval, INTERVALS)
    ci = binomtest(int(passed), int(n)).proportion_ci(
        confidence_level=confidence, method="exact" if interval == "clopper-pearson" else "wilson")
    return float(ci.low), float(ci.high)


def judge(result: Mapping, requirements=REQUIREMENTS, scenario=None) -> dict:
    """``pass``/``fail``/``n/a`` of each requirement (by key) on one sample's result, and
    ``all`` (``fail`` if any fails, else ``pass`` if any passes, else ``n/a``).

    ``n/a``: the requirement's metric is not defined on the sample's ``scenario`` (no
    disturbance to attenuate, no steady-state window: :func:`~..runs.metrics.defined_on`),
    whatever the run did, or it is undefined (NaN) on a finished run.  Otherwise a sample
    that did not finish fails every requirement.
    """
    cells = {}
    for key, _text, _scen, metric, test, threshold in requirements:
        if scenario is not None and not defined_on(metric, scenario):
            cells[key] = "n/a"
        elif result["status"] != "ok":
            cells[key] = "fail"
        else:
            met = requirement_met(test, threshold, float(result[metric]))
            cells[key] = "n/a" if met is None else "pass" if met else "fail"
    vals = list(cells.values())
    cells["all"] = "fail" if "fail" in vals else "pass" if "pass" in vals else "n/a"
    return cells
