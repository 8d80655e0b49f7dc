"""Tests of ctrlbounds.paper (examples, figures, reproduce) and the CLI."""

import csv
import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds import paper
from ctrlbounds.__main__ import main
from ctrlbounds.paper import examples, figures
from ctrlbounds.paper.reproduce import SUMMARY_COLUMNS, SummaryRow, format_table, write_csv

#: Short horizon of the command test (the default 20 s takes ~40 s on 2 cores).
HORIZON = 5.0
RUNS = (
    "ex5_2_9_noise", "ex5_2_9_f0", "ex5_2_11_f0", "ex5_2_11_noise",
    "ex6_5_11", "ex6_5_12", "ex6_gamma1", "ex6_gamma10", "ex6_gamma100",
    "ex7_nominal", "ex7_non_hurwitz",
)


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "ctrlbounds", *args], capture_output=True,
                          text=True, timeout=timeout)


# --- the command ----------------------------------------------------------------


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    proc = _cli("reproduce", "--out", str(out), "--horizon", str(HORIZON), "--no-progress",
                "--no-design")
    return out, proc


@pytest.fixture(scope="module")
def summary(reproduction):
    out, proc = reproduction
    assert proc.returncode == 0, proc.stderr
    with (out / "summary.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_command_succeeds_and_prints_tables(reproduction):
    _, proc = reproduction
    assert proc.returncode == 0, proc.stderr
    header = proc.stdout.splitlines()[0].split()
    assert tuple(header) == SUMMARY_COLUMNS
    assert "gamma study" in proc.stdout
    for name in RUNS:
        assert name in proc.stdout


def test_command_writes_every_file(reproduction):
    out, proc = reproduction
    assert proc.returncode == 0, proc.stderr
    expected = {f"{name}.png" for name in figures.FIGURE_NAMES} | {"summary.csv", "gamma.csv",
                                                                  "deployment.csv"}
    assert {path.name for path in out.iterdir()} == expected
    with (out / "deployment.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["run"] for row in rows] == ["ex5_2_9_noise", "ex5_2_9_f0", "ex7_nominal"]
    for row in rows:   # each search's bracket: the value held, the other end failed
        assert float(row["U_failed"]) < float(row["smallest_U"]) <= 1.05 * float(row["peak_u"])
        h = float(row["largest_h"])
        assert np.isnan(h) or h < float(row["h_failed"])
    assert "Deployment (simulated)" in proc.stdout
    for name in figures.FIGURE_NAMES:
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_has_one_row_per_run(summary):
    assert tuple(summary[0]) == SUMMARY_COLUMNS
    assert tuple(row["run"] for row in summary) == RUNS
    for row in summary:
        assert float(row["t_end"]) == HORIZON
        assert float(row["wall_s"]) > 0
        assert row["certified"]


@pytest.mark.parametrize("name", RUNS)
def test_every_run_stays_inside(summary, name):
    row = next(row for row in summary if row["run"] == name)
    assert row["inside"] == "True"
    assert float(row["min_margin"]) > 0
    assert np.isfinite(float(row["max_abs_u"])) and np.isfinite(float(row["max_abs_eps"]))


def test_certified_column_says_what(summary):
    by_name = {row["run"]: row["certified"] for row in summary}
    assert by_name["ex5_2_9_noise"].startswith("LMI_Th02 alpha=0.5: yes")
    assert by_name["ex6_5_11"].startswith("(5_Th2)")
    assert by_name["ex7_nominal"].startswith("LMI_Th02 on (6_60a)")
    assert by_name["ex7_non_hurwitz"].startswith("n/a: A not Hurwitz")


def test_gamma_claim(reproduction):
    """Fig. 5: a larger gamma keeps y farther from the bounds."""
    out, _ = reproduction
    with (out / "gamma.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(row["gamma"]) for row in rows] == [1.0, 10.0, 100.0]
    margins = [float(row["min_margin"]) for row in rows]
    assert margins[0] < margins[1] < margins[2]
    assert margins[0] < 1e-3 < 0.05 < margins[1]


# --- bad arguments ------------------------------------------------------------------


def test_cli_negative_horizon_exits_2():
    proc = _cli("reproduce", "--horizon", "-1")
    assert proc.returncode == 2
    assert "argument --horizon: must be a finite number of seconds > 0, got '-1'" in proc.stderr


def test_cli_unwritable_folder_exits_2(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    proc = _cli("reproduce", "--out", str(blocker / "sub"))
    assert proc.returncode == 2
    assert "argument --out: cannot write to" in proc.stderr


@pytest.mark.parametrize(
    "argv, message",
    [
        (["reproduce", "--horizon", "0"], "argument --horizon: must be a finite number"),
        (["reproduce", "--horizon", "nan"], "argument --horizon: must be a finite number"),
        (["reproduce", "--horizon", "ten"], "argument --horizon: must be a number of seconds"),
        (["reproduce", "--seed", "-3"], "argument --seed: must be >= 0"),
        (["reproduce", "--design-cases", "0"], "argument --design-cases: must be >= 1"),
        (["reproduce", "--seed", "1.5"], "argument --seed: must be an integer"),
        (["reproduce", "--jobs", "0"], "argument --jobs: must be >= 1"),
        (["reproduce", "--colour"], "unrecognized arguments: --colour"),
        (["draw"], "invalid choice: 'draw'"),
        ([], "the following arguments are required: COMMAND"),
    ],
)
def test_cli_bad_arguments_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_exit_status_1_when_a_run_leaves(tmp_path, monkeypatch, capsys):
    import ctrlbounds.paper.reproduce as rep

    left = SummaryRow("ex5_2_9_noise", False, -1e-9, 1.0, 40.0, 3.25, 0.1, "n/a")
    kept = dataclasses.replace(left, run="ex5_2_9_f0", inside=True, t_end=5.0)
    result = rep.Reproduction((left, kept), (), (), tmp_path / "summary.csv",
                              tmp_path / "gamma.csv", 1.0)
    monkeypatch.setattr(rep, "reproduce", lambda out, **kwargs: result)
    assert main(["reproduce", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "error: 1 run(s) left their corridor: ex5_2_9_noise (at t=3.25)" in err


def test_cli_out_is_a_file_exits_2(tmp_path, capsys):
    blocker = tmp_path / "summary.csv"
    blocker.write_text("")
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--out", str(blocker)])
    assert info.value.code == 2
    assert "exists and is not a folder" in capsys.readouterr().err


# --- the noise of (2_10) ------------------------------------------------------------


def test_noise_is_reproducible_for_a_seed():
    t = np.linspace(0.0, 20.0, 4001)
    first = examples.example5_disturbance(seed=7)(t)
    np.testing.assert_array_equal(first, examples.example5_disturbance(seed=7)(t))
    assert not np.array_equal(first, examples.example5_disturbance(seed=8)(t))


def test_simulation_is_reproducible_for_a_seed():
    a = paper.example5("2_11", seed=3, horizon=2.0).simulate()
    b = paper.example5("2_11", seed=3, horizon=2.0).simulate()
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.outputs, b.outputs)
    assert a.inside


@pytest.fixture(scope="module")
def long_noise():
    """Simulink's block with the paper's settings: power 0.1, Ts 0.1, 200000 samples."""
    return cb.band_limited_white_noise(0.1, 0.1, 20000.0, seed=11)


def test_noise_sample_variance_is_power_over_ts(long_noise):
    samples = long_noise.values[0]
    assert samples.size == 200_000
    # Sample variance of N(0, 1): standard error sqrt(2 / n) = 0.0032.
    assert abs(np.var(samples) - 0.1 / 0.1) < 0.015
    assert abs(np.mean(samples)) < 0.01
    # Gaussian: 68.27 % within one standard deviation (standard error 0.001).
    assert abs(np.mean(np.abs(samples) < 1.0) - 0.6827) < 0.005


def test_noise_integral_has_white_noise_variance(long_noise):
    """The held signal approximates white noise of PSD `power`: var(int_0^W d) = power W."""
    window = 10.0  # 100 samples per window, 2000 windows
    integrals = 0.1 * long_noise.values[0].reshape(-1, 100).sum(axis=1)
    assert abs(np.var(integrals) / (0.1 * window) - 1.0) < 0.15


def test_noise_is_held_between_samples(long_noise):
    t = np.array([0.0, 0.05, 0.0999, 0.1, 0.15])
    d = long_noise(t)[0]
    assert d[0] == d[1] == d[2] != d[3] == d[4]


# --- the builders -------------------------------------------------------------------


def _recipe_id(recipe):
    return "-".join([recipe.builder.__name__.strip("_")]
                    + [str(value) for key, value in recipe.kwargs if key not in ("seed", "horizon")])


@pytest.mark.parametrize("recipe", examples.paper_recipes(horizon=2.0), ids=_recipe_id)
def test_every_run_stays_inside_in_process(recipe):
    run = recipe.build()
    response = run.simulate()
    assert response.inside, f"{run.name} left at t={response.t_exit}"
    assert response.time[-1] == 2.0


def test_example5_corridor_starts_at_g0():
    run = paper.example5("2_9")
    corridor = run.transform.corridor
    assert corridor.upper(0.0)[0] == pytest.approx(4.01)  # ERRATA.md 7
    assert corridor.lower(0.0)[0] == pytest.approx(0.8 * 4.01)
    assert run.f is not None and paper.example5("2_9", disturbance="zero").f is None


@pytest.mark.parametrize("bounds", ["5_11", "5_12"])
def test_example6_corridor_contains_y0(bounds):
    run = paper.example6(bounds)
    y0 = examples.EX6_L @ run.x0
    assert run.transform.corridor.contains(y0, 0.0)
    g0 = np.sqrt(y0 @ y0) + 0.01
    margin = 3.0 if bounds == "5_12" else 0.0
    assert run.transform.corridor.upper(0.0)[0] == pytest.approx(g0 + margin)


def test_example6_plant_parameters():
    model = paper.example6_plant(a1=-5.0, a2=-4.0, a3=-3.5, b=2.0, g_phi=(1.0, -2.0, 3.0)).model
    np.testing.assert_array_equal(model.A[2], [-5.0, -4.0, -3.5])
    np.testing.assert_array_equal(model.B, 2.0 * examples.EX6_B)  # ERRATA.md 12
    np.testing.assert_array_equal(model.G[2], [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(model.G[:2], 0.0)
    np.testing.assert_array_equal(paper.example6_plant().model.A, examples.EX6_A)


def test_gamma_study_scales_only_k2():
    runs = paper.gamma_study((1.0, 10.0))
    laws = [run.clsys.spec.law for run in runs]
    np.testing.assert_array_equal(laws[1].De, 10.0 * laws[0].De)
    np.testing.assert_array_equal(laws[1].Dy, laws[0].Dy)
    assert [run.name for run in runs] == ["ex6_gamma1", "ex6_gamma10"]
    np.testing.assert_array_equal(runs[0].x0, [1.0, 1.0, 0.0])


def test_example7_controller_uses_the_nominal_model():
    nominal = paper.example7("nominal").clsys.spec.law
    other = paper.example7("non_hurwitz").clsys.spec.law
    for name in ("Ac", "Bc", "Cc", "De"):
        np.testing.assert_array_equal(getattr(nominal, name), getattr(other, name))
    assert not paper.example7("non_hurwitz").design["A_hurwitz"]
    custom = paper.example7(paper.example7_plant(2 * examples.EX7_A))
    assert custom.name == "ex7_custom" and custom.figures == ()


def test_modified_runs_are_not_paper_figures():
    assert paper.example5("2_9", x0=(1.0, 1.0)).figures == ()
    assert paper.example6("5_11", gamma=2.0).figures == ()
    assert paper.example6("5_11").figures == ("Fig3", "Fig3a")


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda: paper.example5("2_10"), ValueError, r"^variant must be one of \('2_9', '2_11'\)"),
        (lambda: paper.example5(disturbance="noise"), ValueError, "^disturbance must be one of"),
        (lambda: paper.example6("5_13"), ValueError, "^bounds must be one of"),
        (lambda: paper.example7("unstable"), ValueError, "^plant must be one of"),
        (lambda: paper.example5(horizon=-1.0), ValueError, "^horizon must be a finite number > 0"),
        (lambda: paper.example5(seeds=1), TypeError, "unexpected keyword argument 'seeds'"),
        (lambda: paper.example6_plant(b0=1.0), TypeError, "unexpected keyword argument 'b0'"),
        (lambda: paper.example6("5_11", 10.0), TypeError, "positional argument"),
    ],
)
def test_builders_reject_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_run_is_frozen():
    run = paper.example5("2_9", horizon=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.T = 2.0
    with pytest.raises(TypeError):
        run.design["K"] = 2.0


# --- figures and tables -------------------------------------------------------------


def test_figure_000_draws_the_papers_curves():
    eps = np.linspace(-8.0, 8.0, 161)
    fig = figures.figure_000(eps)
    lines = fig.axes[0].get_lines()[:2]
    np.testing.assert_allclose(lines[0].get_ydata(), eps / (np.abs(eps) + 1) + 1, rtol=1e-14)
    np.testing.assert_allclose(lines[1].get_ydata(),
                               (1.5 * np.exp(eps) + 0.5) / (np.exp(eps) + 1), rtol=1e-14)


def test_every_figure_names_its_runs():
    names = {name for run in paper.all_runs(horizon=1.0) for name in run.figures}
    assert names == set(figures.FIGURE_NAMES) - {"Fig000"}
    with pytest.raises(ValueError, match="^unknown figure 'Fig9'"):
        figures.make_figure("Fig9", {})
    missing = r"^figure Fig1 needs the response\(s\) of \['ex5_2_9_noise'\]"
    with pytest.raises(ValueError, match=missing):
        figures.make_figure("Fig1", {})


def test_table_and_csv(tmp_path):
    rows = (SummaryRow("a", True, 0.5, 1.0, 2.0, 5.0, 0.25, "n/a"),
            SummaryRow("bb", False, -1e-9, 10.0, 20.0, 1.5, 0.5, "yes"))
    lines = format_table(rows).splitlines()
    assert lines[0].split() == list(SUMMARY_COLUMNS) and len(lines) == 4
    assert lines[3].split()[:3] == ["bb", "False", "-1e-09"]
    with write_csv(tmp_path / "s.csv", rows).open(newline="") as handle:
        read = list(csv.DictReader(handle))
    assert read[1]["min_margin"] == "-1e-09" and read[0]["inside"] == "True"


def test_design_table_columns_and_csv(tmp_path):
    """design.csv has the documented columns, in order; its rows pickle and print."""
    import pickle

    from ctrlbounds.paper.design_rows import DESIGN_COLUMNS, DesignRow
    from ctrlbounds.paper.reproduce import format_table, write_csv

    row = DesignRow("paper (5_12)", "[[0.0]]", "[[1.5]]", 0.21875, 0.2224, 192, 42, 0,
                    0.78125, 2.7e-15, 66.45, 12.0)
    path = write_csv(tmp_path / "design.csv", (row,))
    with path.open(newline="") as handle:
        got = list(csv.DictReader(handle))
    assert tuple(got[0]) == DESIGN_COLUMNS and float(got[0]["certified_scale"]) == 0.21875
    assert format_table((row,)).splitlines()[0].split() == list(DESIGN_COLUMNS)
    assert pickle.loads(pickle.dumps(row)) == row
