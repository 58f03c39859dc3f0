"""Robustness studies: seeded designs, intervals that cover a known answer, the worst case,
divergence counted as failure, resume, bad input refused."""

import csv
import json
import math

import numpy as np
import pytest

import supercav_ctrl as sc
from supercav_ctrl import scenarios
from supercav_ctrl.cli.main import main
from supercav_ctrl.studies.experiments import REQUIREMENTS, requirement_met
from supercav_ctrl.studies.robust import robust
from supercav_ctrl.studies.uncertainty import (
    NORMAL_TRUNCATION,
    Uncertain,
    draw,
    judge,
    parse_uncertain,
    proportion_interval,
)

SHORT = scenarios.step(duration=2.5)
FIVE = scenarios.step(duration=5.0)  # long enough for the steady-state window (t >= 4 s)


# ----------------------------------------------------------------------------- pieces
def test_uncertain_specs_and_their_boxes():
    u = parse_uncertain("vehicle.V=70:80")
    assert (u.name, u.distribution, u.box) == ("vehicle.V", "uniform", (70.0, 80.0))
    assert parse_uncertain(" mass_change = uniform:-3:3 ").box == (-3.0, 3.0)
    n = parse_uncertain("disturbance=normal:100:20")
    assert n.distribution == "normal" and n.box == (100 - 3 * 20, 100 + 3 * 20)
    assert n.spec == "disturbance=normal:100.0:20.0"
    assert parse_uncertain(n.spec) == n
    # the inverse distribution functions: uniform is affine, normal truncated at +-3 SD
    assert u.ppf([0.0, 0.5]).tolist() == [70.0, 75.0]
    assert n.ppf(0.5) == pytest.approx(100.0)
    assert n.ppf(0.0) == pytest.approx(100 - NORMAL_TRUNCATION * 20)


def test_requirement_tests():
    assert requirement_met("<", 0.4, 0.3) and not requirement_met("<", 0.4, 0.4)
    assert requirement_met("<=", 0.1, 0.1) and requirement_met(">=", 0.7, 0.7)
    assert requirement_met("<", 0.4, math.inf) is False  # a settling that never came
    assert requirement_met(">=", 0.7, math.nan) is None  # undefined on this run
    with pytest.raises(ValueError, match="unknown"):
        requirement_met("=", 1.0, 1.0)
    ok = dict.fromkeys(sc.metrics.METRIC_KEYS, 0.0) | {"status": "ok",
                                                      "disturbance_attenuation": math.nan}
    cells = judge(ok)
    assert cells["attenuation"] == "n/a"  # no disturbance on this run
    assert {cells[k] for k in ("settling", "overshoot", "mass_error", "chattering")} == {"pass"}
    assert cells["all"] == "pass"  # n/a does not fail
    assert judge(ok | {"overshoot": 5.0})["all"] == "fail"
    diverged = dict.fromkeys(sc.metrics.METRIC_KEYS, math.nan) | {"status": "diverged"}
    assert set(judge(diverged).values()) == {"fail"}


def test_designs_are_seeded_within_the_box_and_balanced():
    unc = [parse_uncertain("vehicle.V=70:80"), parse_uncertain("mass_change=normal:0:1")]
    a, b = draw(unc, 64, 7), draw(unc, 64, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, draw(unc, 64, 8))
    assert a.shape == (64, 2)
    assert (a[:, 0] >= 70).all() and (a[:, 0] < 80).all()
    assert (np.abs(a[:, 1]) <= NORMAL_TRUNCATION).all()
    # scrambled Sobol with a power of 2: exactly half of the points in each half of a side
    assert (a[:, 0] < 75).sum() == 32 and (a[:, 1] < 0).sum() == 32
    lhs = draw(unc, 10, 7, "lhs")
    # a Latin hypercube has one point in each tenth of each side
    assert sorted(np.floor((lhs[:, 0] - 70) / 1.0).astype(int)) == list(range(10))


def test_proportion_interval_is_scipys():
    from scipy.stats import binomtest

    for k, n in ((0, 10), (3, 10), (50, 100), (100, 100)):
        ci = binomtest(k, n).proportion_ci(0.95, method="exact")
        assert proportion_interval(k, n) == pytest.approx((ci.low, ci.high))
        ci = binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert proportion_interval(k, n, interval="wilson") == pytest.approx((ci.low, ci.high))


# ----------------------------------------------------------------------------- known answer
def test_interval_covers_the_known_probability():
    """A requirement that holds on exactly half of the box: the IAE of the state-feedback
    loop grows with the depth command, so 'IAE below the 3 m step's' holds exactly for
    depth < 3 -- half of depth in [2, 4]."""
    loop = sc.closed_loop(sc.state_feedback())
    middle = sc.metrics.compute_metrics(sc.simulate(loop, SHORT, engine="casadi"))["iae"]
    half = [("half", "IAE below the 3 m step's", "step", "iae", "<", middle)]
    for method, interval in (("sobol", "clopper-pearson"), ("lhs", "wilson")):
        res = robust("state-feedback", SHORT, {"depth": (2.0, 4.0)}, samples=64, seed=3,
                     requirements=half, sampler=method, interval=interval, progress=False)
        depth, iae = res["depth"], res["iae"]
        order = np.argsort(depth)
        assert np.all(np.diff(iae[order]) > 0)  # monotone: the pass region is depth < 3
        np.testing.assert_array_equal(res["pass_half"] == "pass", depth < 3.0)
        p, lo, hi = res.probability("half")
        assert lo <= 0.5 <= hi and res.requirements[0]["n"] == 64
        if method == "sobol":  # balanced: exactly 32 of 64 below the middle
            assert p == 0.5


# ----------------------------------------------------------------------------- worst case
def test_worst_case_is_at_least_as_bad_as_every_sample():
    box = {"vehicle.V": (70.0, 80.0), "mass_change": (-3.0, 3.0)}
    res = robust("state-feedback", FIVE, box, samples=16, seed=0, worst="iae",
                 worst_maxiter=4, progress=False)
    w = res.worst
    assert w["status"] == "ok" and w["direction"] == "highest"
    assert w["iae"] >= np.nanmax(res["iae"])
    for name, (lo, hi) in box.items():
        assert lo <= w[name] <= hi
    assert w["evaluations"] > 0 and w["worst_sample"]["iae"] == np.nanmax(res["iae"])
    # re-verified on the python-control path
    assert w["verified"]["status"] == "ok"
    assert w["verified"]["iae"] == pytest.approx(w["iae"], rel=1e-3)
    # a lower bound's worst case is its smallest value
    dist = robust("state-feedback", FIVE, {"disturbance": (100.0, 400.0)}, samples=8,
                  worst="disturbance_attenuation", worst_maxiter=2, verify=False,
                  progress=False)
    w = dist.worst
    assert w["direction"] == "lowest"
    assert w["disturbance_attenuation"] <= np.nanmin(dist["disturbance_attenuation"])


def test_a_diverged_sample_fails_every_requirement_and_is_the_worst_case():
    """... every requirement that applies to the scenario: on this short step the
    steady-state ones and the attenuation do not (n/a, whatever the run did)."""
    from supercav_ctrl.runs.metrics import defined_on

    res = robust("state-feedback", SHORT, {"delta_max": (0.01, 0.35)}, samples=8, seed=1,
                 worst="iae", verify=False, progress=False)
    status = res["status"]
    assert "diverged" in status and "ok" in status
    applies = {r[0]: defined_on(r[3], SHORT) for r in REQUIREMENTS}
    assert applies["settling"] and not applies["attenuation"]
    for row in res:
        if row["status"] == "diverged":
            assert {k: row[f"pass_{k}"] for k in applies} == \
                {k: "fail" if a else "n/a" for k, a in applies.items()}
            assert row["pass_all"] == "fail" and math.isnan(row["iae"])
    n_diverged = int(np.sum(status == "diverged"))
    assert res.summary["counts"]["diverged"] == n_diverged
    over = next(r for r in res.requirements if r["requirement"] == "overshoot")
    assert over["n"] == 8 and over["failed"] >= n_diverged and over["not_finished"] == n_diverged
    assert res.worst["status"] == "diverged" and res.worst["search"].startswith("skipped")
    assert res.worst["delta_max"] < 0.35


# ----------------------------------------------------------------------------- files
def test_a_seed_reproduces_samples_csv_byte_for_byte_also_resumed(tmp_path):
    box = ["vehicle.V=70:80", "mass_change=normal:0:1"]
    kw = dict(samples=12, seed=5, progress=False, chunk=4, jobs=1)
    robust("stwsmc", SHORT, box, out=tmp_path / "a", **kw)
    robust("stwsmc", SHORT, box, out=tmp_path / "b", **kw)
    first = (tmp_path / "a" / "samples.csv").read_bytes()
    assert first == (tmp_path / "b" / "samples.csv").read_bytes()
    robust("stwsmc", SHORT, box, out=tmp_path / "c", **{**kw, "seed": 6})
    assert (tmp_path / "c" / "samples.csv").read_bytes() != first

    def stop(done, total):
        if done >= 4:
            raise KeyboardInterrupt

    part = tmp_path / "part"
    with pytest.raises(KeyboardInterrupt):
        robust("stwsmc", SHORT, box, out=part, callback=stop, **kw)
    assert json.loads((part / "metadata.json").read_text())["status"] == "interrupted"
    with pytest.raises(ValueError, match="--resume"):
        robust("stwsmc", SHORT, box, out=part, **kw)
    seen = []
    robust("stwsmc", SHORT, box, out=part, resume=True,
           callback=lambda done, total: seen.append(done), **kw)
    assert seen[0] == 8  # the four kept samples were not simulated again
    assert (part / "samples.csv").read_bytes() == first
    with pytest.raises(ValueError, match="another robust"):
        robust("stwsmc", SHORT, box, out=part, resume=True, **{**kw, "seed": 6})


def test_cli_writes_samples_summary_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["robust", "--controller", "state-feedback", "--duration", "5",
               "--uncertain", "vehicle.V=70:80", "--uncertain", "disturbance=0:300",
               "--samples", "16", "--seed", "2", "--worst", "iae", "--worst-maxiter", "2",
               "--no-verify", "--jobs", "2", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "16 samples" in printed and "worst iae" in printed
    rows = list(csv.DictReader(open(out / "samples.csv", newline="")))
    assert len(rows) == 16 and [int(r["sample"]) for r in rows] == list(range(16))
    assert {"vehicle.V", "disturbance", "iae", "pass_settling", "pass_all", "status"} <= \
        set(rows[0])
    summary = json.loads((out / "summary.json").read_text())
    assert [r["requirement"] for r in summary["requirements"]] == [r[0] for r in REQUIREMENTS]
    for r in summary["requirements"]:
        assert r["measured_on"] == "step" and r["n"] == 16
        assert 0 <= r["interval"][0] <= r["probability"] <= r["interval"][1] <= 1
    assert {"vehicle.V", "disturbance", "iae"} <= set(summary["worst"])
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "complete" and "supercav-ctrl robust" in meta["command_line"]
    for name in ("distributions.png", "scatter.png"):
        assert (out / name).stat().st_size > 1000


@pytest.mark.parametrize("args, message", [
    (["--uncertain", "vehicle.V=80:70"], "need LO < HI"),
    (["--uncertain", "vehicle.V=75:75"], "need LO < HI"),
    (["--uncertain", "vehicle.nosuch=1:2"], "unknown parameter 'vehicle.nosuch'"),
    (["--uncertain", "mass_change=normal:0:0"], "standard deviation must be > 0"),
    (["--uncertain", "vehicle.V=70"], "NAME=LO:HI"),
    (["--uncertain", "vehicle.V=a:80"], "'a' is not a number"),
    (["--uncertain", "vehicle.V=70:inf"], "not a finite number"),
    (["--uncertain", "vehicle.V=-80:80"], "VehicleParams.V"),
    (["--uncertain", "vehicle.V=70:80", "--uncertain", "vehicle.V=71:72"], "given twice"),
    (["--uncertain", "vehicle.V=70:80", "--samples", "0"], "--samples: 0 is invalid"),
    (["--uncertain", "vehicle.V=70:80", "--samples", "2000000"],
     "--samples: 2,000,000 is invalid"),
    (["--uncertain", "vehicle.V=70:80", "--seed", "-1"], "--seed: -1 is invalid"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, message):
    rc = main(["robust", "--controller", "stwsmc", *args, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_python_api_refuses_bad_input_before_any_work():
    for kw, message in ((dict(samples=0), "samples"), (dict(seed=-3), "seed"),
                        (dict(seed=1.5), "seed"), (dict(worst="nope"), "not a metric"),
                        (dict(sampler="halton"), "sampler"), (dict(interval="x"), "interval")):
        with pytest.raises(ValueError, match=message):
            robust("stwsmc", SHORT, {"vehicle.V": (70, 80)}, progress=False, **kw)
    with pytest.raises(ValueError, match="at least one"):
        robust("stwsmc", SHORT, {}, progress=False)
    with pytest.raises(ValueError, match="integer values"):
        robust("afosmc", SHORT, {"N": (3, 7)}, progress=False)
    with pytest.raises(ValueError, match="LO < HI"):
        Uncertain("vehicle.V", "uniform", 80.0, 70.0)


@pytest.mark.slow
def test_dask_gives_the_same_samples(tmp_path):
    box = {"vehicle.V": (70.0, 80.0), "delta_max": (0.01, 0.35)}
    kw = dict(samples=16, seed=4, progress=False, jobs=2)
    robust("state-feedback", SHORT, box, out=tmp_path / "threads", **kw)
    robust("state-feedback", SHORT, box, out=tmp_path / "dask", executor="dask", **kw)
    assert (tmp_path / "threads" / "samples.csv").read_bytes() == \
        (tmp_path / "dask" / "samples.csv").read_bytes()
