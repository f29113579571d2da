"""Bad input raises ValueError naming the Python argument or the file field and the allowed
range: the command line's checks, reached through the Python API."""

from __future__ import annotations

import numpy as np
import pytest

import detune

from conftest import SHORT_S


@pytest.mark.parametrize(
    "kwargs, named",
    [
        ({"duration": -1.0}, r"^duration = -1 is out of range: allowed \[10, 100000\] s"),
        ({"duration": float("nan")}, r"^duration = NaN"),
        ({"dt": 0.0}, r"^dt = 0 is out of range"),
        ({"dt": 2.0}, r"^dt = 2 is out of range: allowed \[0.001, 1\] s"),
        ({"rudder_weight": -1.0}, r"^rudder_weight = -1 is out of range"),
        ({"ship": "no-such-ship"}, r"ship"),
        ({"name_or_path": "no-such-scenario"}, r"no-such-scenario"),
        ({"name_or_path": "/no/such/file.toml"}, r"/no/such/file.toml"),
    ],
)
def test_scenario_arguments(kwargs, named):
    with pytest.raises(ValueError, match=named):
        detune.Scenario(**kwargs)


@pytest.mark.parametrize(
    "line, replacement, named",
    [
        ("speed_ms = 15.0", "speed_ms = -5.0", r"wind\.speed_ms"),
        ("coefficients = [0.9, 0.95, 0.2]", "coefficients = [0.9, 0.95, 0.2, 0.1]",
         r"(?s)coefficients = .*needs exactly 3 numbers, found 4"),
        ("baseline_gains = [0.0015, 8.0, 0.005, 0.002, 0.4, 20.0]",
         "baseline_gains = [0.0015, 8.0, 0.005, 0.002, 0.4, nan]", r"controller\.baseline_gains"),
        ("radius_m = 2000.0", "radius_m = 1e308", r"path\.radius_m"),
        ("duration_s = 1500.0", "duration_s = 1e308", r"simulation\.duration_s"),
        ('ship = "container5446"', 'ship = "no-such-ship.toml"', r"no-such-ship\.toml"),
        ('name = "paper-circle"', 'name = "x"\n[nonsense]\nx = 1', r"nonsense"),
    ],
)
def test_scenario_file_fields(tmp_path, line, replacement, named):
    text = detune.Scenario("paper-circle").to_toml()
    assert line in text, line
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(line, replacement, 1))
    with pytest.raises(ValueError, match=named):
        detune.Scenario(path)


@pytest.mark.parametrize(
    "table, named",
    [
        ("[de]\npop = 1\n", r"de\.pop"),
        ("[de]\nstagnation_tol = -1.0\n", r"de\.stagnation_tol"),
        ("[ensemble]\nmembers = 2\nwind_speed_ms = [30.0, 10.0]\n", r"ensemble\.wind_speed_ms"),
    ],
)
def test_experiment_tables(tmp_path, table, named):
    path = tmp_path / "bad.toml"
    path.write_text(detune.Scenario("paper-circle").to_toml() + "\n" + table)
    with pytest.raises(ValueError, match=named):
        detune.Scenario(path)


def test_a_scenario_round_trips_through_its_toml(tmp_path, short):
    path = tmp_path / "short.toml"
    path.write_text(short.to_toml())
    again = detune.Scenario(path)
    assert again.to_toml() == short.to_toml()
    assert again.duration == short.duration == SHORT_S


def test_a_files_experiment_tables_survive_to_toml(tmp_path):
    tables = (
        "[ensemble]\nmembers = 3\n\n[de]\npop = 12\n\n"
        "[voyages]\nchanges = [2, 3]\nwind_veer_deg = [-45.0, 45.0]\n"
    )
    path = tmp_path / "tables.toml"
    path.write_text(detune.Scenario("paper-circle").to_toml() + "\n" + tables)
    text = detune.Scenario(path).to_toml()
    for line in ["members = 3", "pop = 12", "[voyages]", "changes = [2, 3]", "wind_veer_deg = [-45.0, 45.0]"]:
        assert line in text, line
    again = tmp_path / "again.toml"
    again.write_text(text)
    assert detune.Scenario(again).to_toml() == text


@pytest.mark.parametrize(
    "kwargs, named",
    [
        ({"backend": "tpu"}, r"unknown backend `tpu`: expected one of auto, cpu"),
        ({"threads": 0}, r"^threads = 0 is out of range: allowed 1 to 1024"),
        ({"threads": 5000}, r"^threads = 5000"),
        ({"ensemble": 0}, r"^ensemble = 0 is out of range: allowed 1 to 4096 members"),
        ({"ensemble": 5000}, r"^ensemble = 5000"),
        ({"ensemble": -3}, r"^ensemble: -3 is not 1 to 4096"),
        ({"ensemble": True}, r"^ensemble: .* not a bool"),
        ({"ensemble": "many"}, r"^ensemble: expected a member count"),
        ({"ensemble": {"members": 2, "colour": 1}}, r"^ensemble: .*colour"),
        ({"ensemble": {"members": 2, "wave_height_m": [1.0]}}, r"^ensemble: .*2 numbers"),
        ({"ensemble": {"members": 0}}, r"^ensemble: the table's members = 0"),
        ({"ensemble": {"members": 2, "current_speed_ms": [-1.0, 2.0]}},
         r"ensemble\.current_speed_ms"),
    ],
)
def test_evaluator_arguments(short, kwargs, named):
    with pytest.raises(ValueError, match=named):
        detune.Evaluator(short, **kwargs)


@pytest.mark.parametrize(
    "gains, named",
    [
        ([[1.0, 2.0, 3.0]], r"^gains: shape \(1, 3\) is not \(N, 6\)"),
        (np.zeros((2, 3, 6)), r"^gains: shape \(2, 3, 6\)"),
        ("fast", r"^gains: expected an array of numbers"),
        ([[0.0015, 8.0, 0.005, 0.002, 0.4, float("nan")]], r"^gains\[0\]\[5\] \(k5\) = NaN"),
        ([[1e308, 8.0, 0.005, 0.002, 0.4, 20.0]], r"^gains\[0\]\[0\] \(k0\) = 1e308 is out of range"),
        ([[0.0015, 8.0, 0.005, 0.002, 0.4, 20.0]] * 2 + [[0.0015, -8.0, 0.005, 0.002, 0.4, 20.0]],
         r"^gains\[2\]\[1\] \(k1\) = -8"),
        ([[0.0015, 8.0, 0.005, 0.9, 0.4, 20.0]], r"^gains\[0\]\[3\] \(k3\) = 0.9 .*<= k4"),
    ],
)
def test_gains(cpu, gains, named):
    with pytest.raises(ValueError, match=named):
        cpu.evaluate(gains)


def test_gains_an_f32_backend_cannot_hold(short):
    ev = detune.Evaluator(short, backend="cpu-f32")
    with pytest.raises(ValueError, match=r"^gains\[0\]\[0\] = 1e-40 .*f32"):
        ev.evaluate([[1e-40, 8.0, 0.005, 0.002, 0.4, 20.0]])


def test_simulate_gains(short):
    with pytest.raises(ValueError, match=r"^gains: shape \(2, 6\) is not \(6,\)"):
        short.simulate(np.tile(short.baseline_gains, (2, 1)))
    with pytest.raises(ValueError, match=r"^gains\[4\] \(k4\) = 1e\+300|^gains\[4\] \(k4\) = 1e300"):
        short.simulate([0.0015, 8.0, 0.005, 0.002, 1e300, 20.0])


@pytest.mark.parametrize(
    "kwargs, named",
    [
        ({"pop": 1}, r"^pop = 1 is out of range"),
        ({"generations": 0}, r"^generations = 0 is out of range"),
        ({"f": 5.0}, r"^f = 5 is out of range"),
        ({"cr": -0.5}, r"^cr = -0.5 is out of range"),
        ({"strategy": "best9"}, r"unknown strategy `best9`"),
        ({"init": "grid"}, r"`grid`"),
        ({"stagnation_tol": -1.0}, r"^stagnation_tol = -1 is out of range"),
        ({"stagnation": 0}, r"^stagnation = 0 is out of range"),
        ({"target_j": float("inf")}, r"^target_j = inf is out of range"),
        ({"ensemble_seed": 3}, r"ensemble_seed applies to a robust tune: give ensemble"),
        ({"ensemble": 2, "ensemble_statistic": "median"}, r"ensemble_statistic `median`"),
        ({"backend": "quantum"}, r"unknown backend `quantum`"),
        ({"callback": 42}, r"^callback: is not callable"),
    ],
)
def test_tune_arguments(short, kwargs, named):
    with pytest.raises(ValueError, match=named):
        detune.tune(short, **kwargs)


def test_no_nan_reaches_a_result_from_a_runaway(short, cpu):
    # Gains at the controller's ceiling drive the rudder to its limits and the run away:
    # an infeasible candidate with finite numbers, never a NaN J or an exception.
    r = cpu.evaluate([[1e4, 1e4, 1e4, 1e4, 1e4, 1e4], list(short.baseline_gains)])
    assert not r["feasible"][0]
    assert np.isfinite(r["J"]).all() and np.isfinite(r["violation"]).all()
    assert r["violation"][0] > 0


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda sc: detune.tune(sc, baseline="no"), "baseline"),
        (lambda sc: detune.tune(sc, pop="many"), "pop"),
        (lambda sc: detune.adapt(sc, bumpless="yes"), "bumpless"),
        (lambda sc: detune.adapt(sc, anchor_departure=1), "anchor_departure"),
        (lambda sc: detune.voyages(sc, 2, anchor_departure="yes"), "anchor_departure"),
        (lambda sc: detune.Evaluator(sc, threads="two"), "threads"),
    ],
)
def test_a_wrong_type_is_a_type_error_whose_traceback_names_the_argument(short, call, argument):
    # The conversion's own message ("'str' object is not an instance of 'bool'") does not name
    # the keyword; the note the binding attaches does, and a traceback prints it under the error.
    with pytest.raises(TypeError) as raised:
        call(short)
    assert f"while processing '{argument}'" in getattr(raised.value, "__notes__", [])


@pytest.mark.parametrize(
    "call, named, allowed",
    [
        # Before, the allocation failed and aborted the interpreter (or the count overflowed).
        (lambda sc: detune.random_gains(sc, 10**11), "n = 100000000000 is out of range",
         "allowed 0 to 16777216 rows"),
        (lambda sc: detune.bench_gains(sc, 2**62), f"pop = {2**62} is out of range",
         "allowed 0 to 16777216 rows"),
        # Before, the batch grew until the system killed the process.
        (lambda sc: detune.tune(sc, pop=8193, ensemble=4096), "pop = 8193 is out of range",
         "at most 8192 with 4096 ensemble members"),
        (lambda sc: detune.Evaluator(sc, backend="cpu", ensemble=4096).evaluate(
            np.tile(sc.baseline_gains, (8193, 1))), "rows = 8193 is out of range",
         "at most 8192 with 4096 ensemble members"),
        # Every voyage's generation is one GPU batch (before: accepted, and it grew as above).
        pytest.param(
            lambda sc: detune.voyages(sc, 1024, pop=40000, backend="gpu"),
            "pop = 40000 is out of range", "at most 32768 with 1024 voyages",
            id="voyages-on-one-gpu"),
    ],
)
def test_a_size_beyond_what_memory_holds_is_refused_before_it_runs(short, call, named, allowed):
    with pytest.raises(ValueError, match=named) as raised:
        call(short)
    assert allowed in str(raised.value)


U64_MAX = 2**64 - 1


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda sc: detune.random_gains(sc, -1), f"n = -1 is out of range: allowed 0 to {U64_MAX}"),
        (lambda sc: detune.random_gains(sc, 4, seed=-3), "seed = -3 is out of range"),
        (lambda sc: detune.random_gains(sc, 4, seed=2**64),
         f"seed = {2**64} is out of range: allowed 0 to {U64_MAX}"),
        (lambda sc: detune.bench_gains(sc, -64), "pop = -64 is out of range"),
        (lambda sc: detune.tune(sc, pop=-8), "pop = -8 is out of range"),
        (lambda sc: detune.tune(sc, generations=2**70), f"generations = {2**70} is out of range"),
        (lambda sc: detune.tune(sc, stagnation=-1), "stagnation = -1 is out of range"),
        (lambda sc: detune.tune(sc, ensemble=4, ensemble_seed=-1), "ensemble_seed = -1 is out"),
        (lambda sc: detune.tune(sc, threads=-2), "threads = -2 is out of range"),
        (lambda sc: detune.tune(sc, ensemble=4, out_of_sample=-4), "out_of_sample = -4 is out"),
        (lambda sc: detune.adapt(sc, offline_generations=-1), "offline_generations = -1 is out"),
        (lambda sc: detune.adapt(sc, seed=-5), "seed = -5 is out of range"),
        (lambda sc: detune.voyages(sc, -2), "count = -2 is out of range"),
        (lambda sc: detune.voyages(sc, 2, voyage_seed=-1), "voyage_seed = -1 is out of range"),
        (lambda sc: detune.voyages(sc, 2, pop=-6), "pop = -6 is out of range"),
        (lambda sc: detune.Evaluator(sc, threads=-1), "threads = -1 is out of range"),
    ],
)
def test_a_negative_or_oversized_count_or_seed_is_a_value_error_naming_it(short, call, message):
    # PyO3's own conversion to an unsigned type raised OverflowError ("can't convert negative
    # int to unsigned"), naming the keyword only in a note and only from Python 3.11.
    with pytest.raises(ValueError) as raised:
        call(short)
    assert message in str(raised.value)


def test_every_flag_a_message_may_name_has_its_keyword():
    """Messages come from the command line's checks and name its flags; python/src/errors.rs
    renames each flag the API takes to the keyword that carries it. Each flag of that table is
    still a flag of some command and each keyword is still declared, so renaming either one
    cannot leave a message that names neither."""
    import re

    from conftest import REPO, run_cli

    table = re.findall(
        r'\("(--[a-z-]+)", "([a-z_]+)(?:=False)?"\)',
        (REPO / "python" / "src" / "errors.rs").read_text(encoding="utf-8"),
    )
    assert len(table) >= 30, table
    helps = "".join(
        run_cli(*command, "--help").stdout
        for command in [["tune"], ["compare"], ["simulate"], ["adapt"], ["bench"]]
    )
    declared = "".join(
        (REPO / "python" / "detune" / name).read_text(encoding="utf-8")
        for name in ["_detune.pyi", "__init__.py"]
    )
    for flag, keyword in table:
        assert re.search(re.escape(flag) + r"(?![a-z-])", helps), f"{flag} is no flag"
        assert re.search(rf"\b{keyword}\s*:", declared), f"{keyword} (for {flag}) is not declared"
