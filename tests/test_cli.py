"""The cmms-plan command."""

import csv

import pytest
from PIL import Image

from cmms_drake.cli import UR5_NOTE, cli_message, main
from cmms_drake.paper import CSV_HEADER


def titles(folder):
    """The title each written figure carries (its PNG "Title"), by file name."""
    return {path.name: Image.open(path).text["Title"] for path in folder.glob("*.png")}


def table(folder):
    return list(csv.DictReader(open(folder / "table.csv")))


def test_one_case_writes_table_plots_and_recording(tmp_path, capfd):
    code = main(["--case", "5.3", "--method", "old", "--integrator", "switching", "--gridpoints", "40",
                 "--output", str(tmp_path)])
    assert code == 0
    out, err = capfd.readouterr()
    assert "case 5.3: planned, simulated" in out and "393" in out
    assert "Meshcat listening" not in out + err  # only with --meshcat
    rows = table(tmp_path)
    assert len(rows) == 1 and rows[0]["method"] == "old" and float(rows[0]["traversal time (ms)"]) > 100
    names = {p.name for p in tmp_path.iterdir()}
    assert "case_5.3_switching_phase_plane.png" in names and "case_5.3_old_switching_simulation.html" in names
    assert len([n for n in names if n.endswith(".png")]) == 5
    for name, text in titles(tmp_path).items():
        assert "case 5.3" in text and "OLD" in text and "switching" in text, (name, text)
        assert "reachability" not in text, (name, text)


def test_method_and_alpha_reach_the_figures(tmp_path):
    lpp, fixed = tmp_path / "lpp", tmp_path / "fixed"
    assert main(["--case", "5.1", "--method", "lpp", "--integrator", "reachability", "--gridpoints", "30",
                 "--no-simulation", "--output", str(lpp)]) == 0
    shown = titles(lpp)
    assert set(shown) == {"case_5.1_reachability_phase_plane.png", "case_5.1_lpp_reachability_joint_torques.png",
                          "case_5.1_lpp_reachability_end_effector_forces.png"}  # LPP has no load split
    assert all("LPP" in text and "OLD" not in text for text in shown.values())
    assert main(["--case", "5.1", "--method", "fixed", "--alpha", "0.3", "--integrator", "reachability",
                 "--gridpoints", "30", "--no-simulation", "--output", str(fixed)]) == 0
    shown = titles(fixed)
    assert "case_5.1_fixed_a0.3_reachability_load_distribution.png" in shown
    assert "case_5.1_fixed_a0.3_reachability_joint_torques.png" in shown
    assert all("fixed alpha = 0.3" in text for text in shown.values()), shown
    assert [row["method"] for row in table(fixed)] == ["fixed a=0.3"]


def test_alpha_without_fixed_is_refused(tmp_path, capsys):
    assert main(["--alpha", "0.3", "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cmms-plan: error:") and "--method fixed" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "table.csv").exists()


def test_a_case_that_one_integrator_cannot_plan_is_reported_in_its_row(tmp_path, capsys):
    code = main(["--case", "5.1", "--method", "old", "--gridpoints", "3", "--no-simulation", "--no-plots",
                 "--output", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    rows = {row["integrator"]: row for row in table(tmp_path)}
    assert rows["reachability"]["error"] == "" and float(rows["reachability"]["traversal time (ms)"]) > 0
    failed = rows["switching"]
    assert failed["error"].startswith("SwitchingError:") and failed["traversal time (ms)"] == ""
    assert "--integrator reachability" in failed["error"] and "integrator='reachability'" not in failed["error"]
    assert "failed" in out and "--integrator reachability" in out and "integrator='" not in out


def test_discretization_advice_names_the_flags_and_they_are_exposed(tmp_path, capsys):
    argv = ["--case", "5.2", "--method", "lpp", "--integrator", "switching", "--gridpoints", "4",
            "--max-refinements", "0", "--no-simulation", "--no-plots", "--output", str(tmp_path)]
    assert main(argv) == 0
    error = table(tmp_path)[0]["error"]
    assert error.startswith("DiscretizationError:") and "after 0 refinement(s)" in error
    for flag in ("--max-refinements", "--torque-tolerance", "--gridpoints"):
        assert flag in error
    assert "max_refinements" not in error and "torque_tolerance" not in error
    # The flags work: without the check the same grid plans.
    assert main(argv + ["--torque-tolerance", "none"]) == 0
    assert table(tmp_path)[0]["error"] == ""


def test_cli_messages_translate_python_advice_and_numpy_reprs():
    text = cli_message("ratio np.float64(1.59425) at s = np.float64(0.5) in array([1., 2.]): "
                       "use integrator='reachability', a larger max_refinements or torque_tolerance")
    assert text == ("ratio 1.59425 at s = 0.5 in [1., 2.]: use --integrator reachability, a larger "
                    "--max-refinements or --torque-tolerance")


def test_csv_states_its_units_and_uses_milliseconds(tmp_path, capsys):
    assert main(["--case", "5.1", "--method", "fixed", "--integrator", "reachability", "--gridpoints", "30",
                 "--no-simulation", "--no-plots", "--output", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    header = next(csv.reader(open(tmp_path / "table.csv")))
    assert tuple(header) == CSV_HEADER
    assert "traversal time (ms)" in header and "compute time (s)" in header
    assert "switching points (path parameter s)" in header
    row = table(tmp_path)[0]
    screen = next(line for line in out.splitlines() if line.startswith("5.1 "))
    assert f"{float(row['traversal time (ms)']):.1f}" in screen.split()  # the screen's ms
    assert row["switching points (path parameter s)"] in screen.split()  # formatted alike
    assert "p.steps" in out and "phase-plane steps" in out  # the footer explains the columns


def test_bad_options_give_one_line_errors_without_numpy_reprs(capsys, tmp_path):
    for argv, message in [(["--gridpoints", "2"], "--gridpoints must be at least 3"),
                          (["--method", "fixed", "--alpha", "2"], "--alpha must lie in"),
                          (["--system", "three_planar_arms", "--method", "fixed", "--alpha", "0.5"], "3 shares"),
                          (["--system", "three_planar_arms", "--case", "5.1"], "--system paper"),
                          (["--torque-tolerance", "-1"], "--torque-tolerance")]:
        assert main(argv + ["--output", str(tmp_path)]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("cmms-plan: error:") and message in err and len(err.strip().splitlines()) == 1, err
        assert "np." not in err


def test_unknown_choice_exits_nonzero(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--case", "9.9"])
    assert info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_help_documents_every_option_and_the_columns(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for option in ("--system", "--case", "--method", "--alpha", "--integrator", "--gridpoints", "--torque-tolerance",
                   "--max-refinements", "--output", "--no-plots", "--no-simulation", "--meshcat"):
        assert option in text
    for column in ("p.steps", "p.cpu s", "three_planar_arms", "ur5_pair", "velocity limits"):
        assert column in " ".join(text.split())


def test_three_planar_arms_one_row_per_method_and_figures_per_method(tmp_path, capsys):
    assert main(["--system", "three_planar_arms", "--integrator", "reachability", "--gridpoints", "25",
                 "--no-simulation", "--output", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = table(tmp_path)
    assert [row["method"] for row in rows] == ["lpp", "old", "fixed equal"]  # OLD over the simplex
    assert all(row["case"] == "three_planar_arms" and float(row["traversal time (ms)"]) > 0 and row["steps"]
               for row in rows)
    assert "paper ms" not in out and "system" in out
    shown = titles(tmp_path)
    for method, title in (("lpp", "LPP"), ("fixed_equal", "fixed equal split")):
        for figure in ("joint_torques", "wrench_norms"):
            text = shown[f"three_planar_arms_{method}_reachability_{figure}.png"]
            assert "three planar arms" in text and title in text and "reachability" in text
    assert "three_planar_arms_fixed_equal_reachability_load_distribution.png" in shown
    assert "three_planar_arms_lpp_reachability_load_distribution.png" not in shown


def test_ur5_pair_is_planned_within_its_velocity_limits(tmp_path, capsys):
    from cmms_drake.robots import MissingExtraError, example_robot_data_directory
    try:
        example_robot_data_directory()
    except MissingExtraError as error:
        pytest.skip(str(error))
    assert main(["--system", "ur5_pair", "--method", "lpp", "--integrator", "reachability", "--gridpoints", "20",
                 "--no-simulation", "--no-plots", "--output", str(tmp_path)]) == 0
    assert UR5_NOTE in capsys.readouterr().out
    rows = table(tmp_path)
    assert len(rows) == 1 and rows[0]["error"] == "" and float(rows[0]["traversal time (ms)"]) > 0


def test_progress_bar_over_the_cases_of_a_multi_case_run(tmp_path, monkeypatch):
    bars = []

    class Bar:
        def __init__(self, total, **options):
            self.total, self.count, self.descriptions = total, 0, []
            bars.append(self)

        def update(self, n):
            self.count += n

        def set_description_str(self, text, refresh=True):
            self.descriptions.append(text)

        def write(self, text, file=None):
            print(text, file=file)

        def close(self):
            pass

    monkeypatch.setattr("tqdm.tqdm", Bar)
    argv = ["--method", "fixed", "--integrator", "reachability", "--gridpoints", "20", "--no-plots",
            "--no-simulation", "--output", str(tmp_path)]
    assert main(argv + ["--case", "5.1"]) == 0
    assert bars == []  # one case: no bar
    assert main(argv + ["--case", "5.1", "--case", "5.3"]) == 0
    assert len(bars) == 1 and bars[0].total == bars[0].count == 2
    assert any("case 5.3" in text for text in bars[0].descriptions)
