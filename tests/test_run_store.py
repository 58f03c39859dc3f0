"""``reproduce --resume``: finished runs are kept as they finish and taken back only for the
same job."""

import pickle

from supercav_ctrl.loop import scenarios
from supercav_ctrl.studies import experiments
from supercav_ctrl.studies.experiments import Job, RunStore, run_jobs


def _jobs():
    step = scenarios.step(duration=1.0)
    return [Job("afosmc/step", "afosmc", step, engine="casadi"),
            Job("stwsmc/step", "stwsmc", step, engine="casadi")]


def test_finished_runs_are_kept_and_not_run_again(tmp_path, monkeypatch):
    store = RunStore(tmp_path / "runs")
    first = run_jobs(_jobs(), n_jobs=1, progress=False, store=store)
    assert store.count() == 2
    calls = []
    real = experiments._run_jobs
    monkeypatch.setattr(experiments, "_run_jobs",
                        lambda *a: calls.extend(j for _i, j in a[1]) or real(*a))
    again = run_jobs(_jobs(), n_jobs=1, progress=False, store=store)
    assert calls == []  # both taken back from the store
    for a, b in zip(first, again, strict=True):
        assert a.metrics["iae"] == b.metrics["iae"]


def test_a_run_of_another_job_or_a_cut_file_is_run_again(tmp_path, monkeypatch):
    store = RunStore(tmp_path / "runs")
    run_jobs(_jobs(), n_jobs=1, progress=False, store=store)
    (tmp_path / "runs" / "000.pkl").write_bytes(b"\x80\x04cut by a kill")  # damaged
    other = _jobs()
    other[1] = Job("stwsmc/step", "stwsmc", scenarios.step(duration=1.0),
                   (("k1", 60.0),), engine="casadi")  # another job at the same place
    calls = []
    real = experiments._run_jobs
    monkeypatch.setattr(experiments, "_run_jobs",
                        lambda *a: calls.extend(j for _i, j in a[1]) or real(*a))
    results = run_jobs(other, n_jobs=1, progress=False, store=store)
    assert [j.label for j in calls] == ["afosmc/step", "stwsmc/step"]
    with open(tmp_path / "runs" / "001.pkl", "rb") as fh:
        key, kept = pickle.load(fh)
    assert key == repr(other[1]) and kept.metrics["iae"] == results[1].metrics["iae"]
