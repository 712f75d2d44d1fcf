"""The cmms-plan command."""

import csv

import pytest

from cmms_drake.cli import main


def test_one_case_writes_table_plots_and_recording(tmp_path, capsys):
    code = main(["--case", "5.3", "--method", "old", "--integrator", "switching", "--gridpoints", "40",
                 "--output", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "case 5.3: planned, simulated" in out and "393" in out
    rows = list(csv.DictReader(open(tmp_path / "table.csv")))
    assert len(rows) == 1 and rows[0]["method"] == "old" and float(rows[0]["traversal_time"]) > 0
    names = {p.name for p in tmp_path.iterdir()}
    assert "case_5.3_phase_plane.png" in names and "case_5.3_old_simulation.html" in names
    assert len([n for n in names if n.endswith(".png")]) == 5


@pytest.mark.parametrize("argv, message", [
    (["--gridpoints", "2"], "--gridpoints must be at least 3"),
    (["--method", "fixed", "--alpha", "2"], "--alpha must lie in"),
])
def test_bad_options_give_one_line_errors(argv, message, capsys, tmp_path):
    assert main(argv + ["--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cmms-plan: error:") and message in err and len(err.strip().splitlines()) == 1


def test_unknown_choice_exits_nonzero(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--case", "9.9"])
    assert info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_help_documents_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for option in ("--case", "--method", "--alpha", "--integrator", "--gridpoints", "--output", "--meshcat"):
        assert option in text
