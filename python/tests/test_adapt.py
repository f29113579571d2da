"""`detune.adapt` and `detune.voyages` are `detune adapt` and `detune adapt --voyages`: the
command line's summary for the same options, the four trajectories, and bad input named by
the Python argument."""

from __future__ import annotations

import numpy as np
import pytest

import detune

from conftest import cli_json, without_times

# A 200 s voyage re-tuned every 100 s over 60 s (NP 6 x 2 generations), fixed tunes of 2
# generations, on one thread.
SHORT = dict(retune_every=100.0, horizon=60.0, pop=6, generations=2, offline_generations=2,
             threads=1)
SHORT_FLAGS = ["--scenario", "paper-circle", "--duration", "200", "--retune-every", "100",
               "--horizon", "60", "--pop", "6", "--generations", "2",
               "--offline-generations", "2", "--threads", "1", "--no-plots", "--json"]
RETUNE_TIMES = ("wall_s", "real_time_factor")


@pytest.fixture(scope="module")
def voyage() -> detune.Scenario:
    return detune.Scenario("paper-circle", duration=200.0)


def untimed(summary):
    """A summary without what depends on the machine's speed."""
    out = {k: v for k, v in summary.items()
           if k not in ("mean_real_time_factor", "min_real_time_factor")}
    out["retunes"] = [{k: v for k, v in r.items() if k not in RETUNE_TIMES}
                      for r in summary["retunes"]]
    return out


def test_adapt_is_the_command_lines_adapt(tmp_path, voyage):
    cli = cli_json("adapt", *SHORT_FLAGS, "--seed", "4", "--out", str(tmp_path / "run"))
    r = detune.adapt(voyage, seed=4, **SHORT)
    assert untimed(r["summary"]) == untimed(cli)
    assert [run["label"] for run in r["summary"]["runs"]] == [
        "fixed baseline", "departure-tuned", "oracle offline-tuned",
        "adaptive (receding horizon)"]
    assert sorted(r["trajectories"]) == ["adaptive", "baseline", "departure", "oracle"]
    steps = voyage.steps + 1
    for name, columns in r["trajectories"].items():
        assert columns["t_s"].shape == (steps,), name
        assert np.all(np.isfinite(columns["y_m"])), name


def test_anchor_departure_is_the_command_lines(tmp_path, voyage):
    cli = cli_json("adapt", *SHORT_FLAGS, "--seed", "4", "--out", str(tmp_path / "run"))
    r = detune.adapt(voyage, seed=4, **SHORT)
    assert untimed(r["summary"]) == untimed(cli)
    assert r["summary"]["settings"]["anchor_departure"] is True
    cli_free = cli_json("adapt", *SHORT_FLAGS, "--seed", "4", "--no-anchor-departure",
                        "--out", str(tmp_path / "free"))
    free = detune.adapt(voyage, seed=4, anchor_departure=False, **SHORT)
    assert untimed(free["summary"]) == untimed(cli_free)
    assert free["summary"]["settings"]["anchor_departure"] is False


def test_given_fixed_gains_are_used_instead_of_tuning(voyage):
    gains = voyage.baseline_gains
    r = detune.adapt(voyage, departure_gains=gains, offline_gains=gains, **SHORT)
    assert r["summary"]["departure_gains"] == gains.tolist()
    assert r["summary"]["oracle_gains"] == gains.tolist()
    runs = r["summary"]["runs"]
    assert runs[0]["J"] == runs[1]["J"] == runs[2]["J"]


def test_voyages_is_the_command_lines_adapt_voyages(tmp_path, voyage):
    cli = cli_json("adapt", "--voyages", "2", "--voyage-seed", "3", *SHORT_FLAGS,
                   "--out", str(tmp_path / "run"))
    r = detune.voyages(voyage, 2, voyage_seed=3, **SHORT)
    for report in (r, cli):
        for o in report["outcomes"]:
            del o["mean_retune_s"], o["max_retune_s"], o["sail_s"]
    assert r == cli
    assert len(r["outcomes"]) == 2 and len(r["paired"]) == 4
    # An earlier run's fixed gains are taken from its folder, as --fixed-from takes them.
    again = detune.voyages(voyage, 2, voyage_seed=3, fixed_from=tmp_path / "run",
                           **{**SHORT, "horizon": 80.0})
    for a, b in zip(r["outcomes"], again["outcomes"]):
        assert a["departure_gains"] == b["departure_gains"]
        assert a["oracle_gains"] == b["oracle_gains"]


@pytest.mark.parametrize("call, argument", [
    (lambda s: detune.adapt(s, horizon=-1.0), "horizon = -1"),
    (lambda s: detune.adapt(s, retune_every=0.0), "retune_every = 0"),
    (lambda s: detune.adapt(s, model_mismatch=float("nan")), "model_mismatch = NaN"),
    (lambda s: detune.adapt(s, offline_generations=0), "offline_generations = 0"),
    (lambda s: detune.adapt(s, departure_gains=[1.0, 2.0]), "departure_gains"),
    (lambda s: detune.adapt(s, offline_gains=[np.nan] * 6), "offline_gains"),
    (lambda s: detune.adapt(s, backend="tpu"), "tpu"),
    (lambda s: detune.voyages(s, 0), "count = 0"),
    (lambda s: detune.voyages(s, 2, fixed_from="/nonexistent"), "fixed_from"),
    (lambda s: detune.adapt(s, callback=3), "callback"),
    (lambda s: detune.voyages(s, 2, callback="stop"), "callback"),
])
def test_bad_input_names_the_argument(voyage, call, argument):
    with pytest.raises(ValueError) as raised:
        call(voyage)
    message = str(raised.value)
    assert argument in message, message
    assert "--" not in message.split(":")[0], message


def test_adapts_callback_hears_every_retune_and_can_end_the_voyage(voyage):
    heard = []
    whole = detune.adapt(voyage, seed=4, callback=heard.append, **SHORT)
    assert heard == whole["summary"]["retunes"]
    assert "interrupted_at_s" not in whole["summary"]

    shown = []

    def stop_at_once(record):
        shown.append(record)
        return True

    stopped = detune.adapt(voyage, seed=4, callback=stop_at_once, **SHORT)
    summary = stopped["summary"]
    # The re-tune shown flies its 100 s; the voyage ends at the next re-tune's time.
    assert len(shown) == 1 and summary["retunes"] == shown
    assert summary["interrupted_at_s"] == 100.0
    assert untimed(summary)["retunes"] == untimed(whole["summary"])["retunes"][:1]
    assert stopped["trajectories"]["adaptive"]["t_s"][-1] == pytest.approx(100.0)
    # The fixed controllers still sail the whole voyage.
    assert stopped["trajectories"]["baseline"]["t_s"].shape == (voyage.steps + 1,)
    # The stop was that run's alone: the next run sails to the end.
    assert "interrupted_at_s" not in detune.adapt(voyage, seed=4, **SHORT)["summary"]


def test_voyages_callback_hears_each_voyage_and_can_stop_the_rest(voyage):
    heard = []
    whole = detune.voyages(voyage, 3, voyage_seed=3, callback=heard.append, **SHORT)
    assert not whole["interrupted"]
    assert heard == whole["outcomes"]

    def first_only(outcome):
        return True

    stopped = detune.voyages(voyage, 3, voyage_seed=3, callback=first_only, **SHORT)
    assert stopped["interrupted"]
    assert [o["index"] for o in stopped["outcomes"]] == [0]
    assert stopped["outcomes"][0]["runs"] == whole["outcomes"][0]["runs"]


def test_finished_continues_a_stopped_run_and_extends_a_finished_one(tmp_path, voyage):
    whole = detune.voyages(voyage, 3, voyage_seed=3, **SHORT)
    stopped = detune.voyages(voyage, 3, voyage_seed=3, callback=lambda o: True, **SHORT)
    assert [o["index"] for o in stopped["outcomes"]] == [0]
    heard = []
    resumed = detune.voyages(voyage, 3, voyage_seed=3, finished=stopped,
                             callback=heard.append, **SHORT)
    assert [o["index"] for o in heard] == [1, 2]
    assert not resumed["interrupted"]
    assert without_times(resumed) == without_times(whole)
    # The voyage that had finished is reported as it was, its wall times included.
    assert resumed["outcomes"][0] == stopped["outcomes"][0]
    # A run of two voyages (here the command line's folder) extended to three is the run of
    # three.
    cli_json("adapt", "--voyages", "2", "--voyage-seed", "3", *SHORT_FLAGS,
             "--out", str(tmp_path / "run"))
    extended = detune.voyages(voyage, 3, voyage_seed=3,
                              finished=tmp_path / "run" / "voyages.json", **SHORT)
    assert without_times(extended) == without_times(whole)
    # With nothing left to sail, the report is the one given.
    heard.clear()
    again = detune.voyages(voyage, 3, voyage_seed=3, finished=whole, callback=heard.append,
                           **SHORT)
    assert heard == [] and again == whole


@pytest.mark.parametrize("change, why", [
    (dict(horizon=80.0), "its settings.horizon_s is 60.0, this run's 80.0"),
    (dict(voyage_seed=4), "its voyages.seed is 3, this run's 4"),
    (dict(offline_generations=3), "its offline_de.generations is 2, this run's 3"),
    (dict(count=1), "at most this run's 1 voyages"),
    (dict(backend="cpu-f32"), "re-tuned on cpu-f64"),
])
def test_finished_from_another_run_is_refused_naming_the_setting(voyage, stopped_run, change,
                                                                 why):
    args = {**SHORT, "voyage_seed": 3, "count": 2, **change}
    count = args.pop("count")
    with pytest.raises(ValueError) as raised:
        detune.voyages(voyage, count, finished=stopped_run, **args)
    message = str(raised.value)
    assert message.startswith("finished: ") and why in message, message


def test_finished_that_is_no_report_is_refused(voyage, stopped_run, tmp_path):
    for bad in (3, {"outcomes": []}, {**stopped_run, "outcomes": stopped_run["outcomes"] * 2},
                {**stopped_run, "voyages": np.arange(3)}):
        with pytest.raises(ValueError, match="^finished: "):
            detune.voyages(voyage, 2, voyage_seed=3, finished=bad, **SHORT)
    with pytest.raises(ValueError, match="^finished: cannot read .*nothing-here"):
        detune.voyages(voyage, 2, voyage_seed=3, finished=tmp_path / "nothing-here", **SHORT)


def test_finished_must_have_sailed_with_the_fixed_gains_given(tmp_path, voyage, stopped_run):
    cli_json("adapt", "--voyages", "2", "--voyage-seed", "3", *SHORT_FLAGS,
             "--out", str(tmp_path / "run"))
    # The folder's gains are those the stopped run tuned (the same seeds).
    r = detune.voyages(voyage, 2, voyage_seed=3, finished=stopped_run,
                       fixed_from=tmp_path / "run", **SHORT)
    assert [o["index"] for o in r["outcomes"]] == [0, 1]
    edited = {**stopped_run, "outcomes": [dict(o) for o in stopped_run["outcomes"]]}
    edited["outcomes"][0]["oracle_gains"] = [g * 1.5 for g in edited["outcomes"][0]["oracle_gains"]]
    with pytest.raises(ValueError, match="voyage 0 finished with other departure or oracle"):
        detune.voyages(voyage, 2, voyage_seed=3, finished=edited, fixed_from=tmp_path / "run",
                       **SHORT)


def test_finished_from_before_backends_were_recorded_needs_the_backend_named(voyage,
                                                                           stopped_run):
    """A report written before reports recorded their backend (2026-12-21) continues on the
    backend given (by default `cpu`), which it cannot check; `auto` has nothing to take and is
    refused, naming the backend."""
    old = {k: v for k, v in stopped_run.items() if k != "backend"}
    with pytest.raises(ValueError, match="^finished: .*backend.*not recorded"):
        detune.voyages(voyage, 2, voyage_seed=3, finished=old, backend="auto", **SHORT)
    r = detune.voyages(voyage, 2, voyage_seed=3, finished=old, **SHORT)
    assert [o["index"] for o in r["outcomes"]] == [0, 1]
    assert r["backend"].startswith("not recorded") and "resumed on cpu-f64" in r["backend"]


@pytest.fixture(scope="module")
def stopped_run(voyage):
    """Two voyages of seed 3 stopped after the first."""
    return detune.voyages(voyage, 2, voyage_seed=3, callback=lambda o: True, **SHORT)


def test_a_callbacks_exception_stops_the_run_and_is_raised(voyage):
    heard = []

    def failing(outcome):
        heard.append(outcome["index"])
        raise RuntimeError("enough")

    with pytest.raises(RuntimeError, match="enough"):
        detune.voyages(voyage, 3, voyage_seed=3, callback=failing, **SHORT)
    assert heard == [0]
    with pytest.raises(RuntimeError, match="enough"):
        detune.adapt(voyage, callback=failing_retune, **SHORT)


def failing_retune(record):
    raise RuntimeError("enough")


def test_a_files_de_table_is_said_to_be_unread(tmp_path):
    base = detune.Scenario("paper-circle", duration=200.0).to_toml()
    path = tmp_path / "with-de.toml"
    path.write_text(base + "\n[de]\npop = 7\n")
    with_de = detune.Scenario(str(path))
    with pytest.warns(UserWarning, match=r"\[de\] table is tune's and adapt does not read it"):
        r = detune.adapt(with_de, seed=4, **SHORT)
    plain = detune.adapt(detune.Scenario("paper-circle", duration=200.0), seed=4, **SHORT)
    assert untimed(r["summary"]) == untimed(plain["summary"])
    with pytest.warns(UserWarning, match="does not read it"):
        detune.voyages(with_de, 1, **SHORT)
