"""The command line's contract: exit status 2 and one stderr line naming the problem for bad
input, one JSON document on stdout with --json."""

import json
import subprocess
import sys

import pytest

from rocketjax.cli import main

BAD = [
    ("[vehicle]\ncd = -0.3\n", "cd"),
    ("[launch]\nelevation_deg = 200\n", "elevation_deg"),
    ("[launch]\nlatitude_deg = 91\n", "latitude_deg"),
    ("[vehicle]\nfuel_mass_kg = 4500\n", "fuel_mass_kg"),
    ("[vehicle]\nmass_flow_kgps = 0\n", "mass_flow_kgps"),
    ("[vehicle]\nmass_flow_kgps = -5\n", "mass_flow_kgps"),
    ("[vehicle]\ncdd = 0.3\n", "cdd"),
    ("[rocket]\ncd = 0.3\n", "rocket"),
    ("[launch]\nazimuth_deg = \"east\"\n", "azimuth_deg"),
    ("[launch]\nspeed_mps = true\n", "speed_mps"),
    ("[launch]\nepoch = \"yesterday\"\n", "epoch"),
    ("[solver]\npowered_steps = 2.5\n", "powered_steps"),
    ("[vehicle\ncd = 0.3\n", "TOML"),
]


@pytest.mark.parametrize("text,needle", BAD)
def test_bad_scenario_exits_2_with_one_line(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["nominal", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "bad.toml" in lines[0]
    assert "Traceback" not in err


def test_missing_file(capsys):
    assert main(["nominal", "no/such/scenario.toml"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no/such/scenario.toml" in err


@pytest.mark.parametrize("argv,needle", [
    (["nominal", "--frame", "ecef"], "--frame"),
    (["footprint", "--samples", "-5"], "--samples"),
    (["footprint", "--samples", "ten"], "--samples"),
    (["launch"], "launch"),
    (["target", "--lat", "nan", "--lon", "3"], "--lat"),
    (["target", "--lat", "25", "--lon", "80", "--max-iter", "65"], "--max-iter"),
    (["target", "--lat", "25", "--lon", "80", "--max-iter", "0"], "--max-iter"),
    (["target", "--lat", "25", "--lon", "80", "--robust", "--max-iter", "100"], "--max-iter"),
    (["target", "--lat", "25", "--lon", "80", "--tol-m", "1e9"], "--tol-m"),
    (["target", "--range-km", "100", "--tol-m", "10001"], "--tol-m"),
    (["target", "--range-km", "100", "--robust", "--samples", "1000001"], "--samples"),
])
def test_bad_arguments_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_process_level_exit_status_and_no_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[vehicle]\nfuel_mass_kg = 5000\n")
    r = subprocess.run([sys.executable, "-m", "rocketjax", "nominal", str(path), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stdout == ""
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_out_dir_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["nominal", "--out", str(f / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_json_is_one_document(capsys):
    assert main(["nominal", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "landed"
    assert abs(doc["landing_lon_deg"] - 87.3408) < 1e-3


def _subparsers():
    from rocketjax.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return parser, sub.choices


def test_help_of_every_option_with_its_default():
    parser, commands = _subparsers()
    texts = [parser.format_help()]
    for name, p in commands.items():
        text = p.format_help()
        texts.append(text)
        assert p.description, name
        for a in p._actions:
            if a.dest in ("help",):
                continue
            assert a.help, (name, a.dest)
            if a.option_strings and a.default is not None and a.default is not False:
                assert "default" in p.formatter_class("x")._get_help_string(a), (name, a.dest)
        for opt in ("--json", "--out"):
            assert opt in text
    for t in texts:
        assert "``" not in t  # no raw markup
    help_of = {name: " ".join(p.format_help().split()) for name, p in commands.items()}
    assert "(default: 0)" in help_of["footprint"] and "(default: 10000)" in help_of["footprint"]
    assert "--samples N" in help_of["footprint"] and "--range-km R" in help_of["target"]
    assert "(default: 10)" in help_of["target"] and "(default: 1.0)" in help_of["target"]


def test_error_names_the_option_once(capsys):
    assert main(["footprint", "--samples", "-5"]) == 2
    assert capsys.readouterr().err == "rocketjax: error: --samples must be positive, got -5\n"
    assert main(["footprint", "--samples", "ten"]) == 2
    assert capsys.readouterr().err == "rocketjax: error: --samples must be an integer, got 'ten'\n"


def test_failed_command_leaves_no_out_directory(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\ncd = -1\n")
    assert main(["nominal", str(bad), "--out", str(tmp_path / "a" / "b")]) == 2
    assert not (tmp_path / "a").exists()
    assert main(["footprint", "--seed", "-1", "--samples", "8", "--out", str(tmp_path / "c")]) == 2
    assert not (tmp_path / "c").exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    assert main(["footprint", "--seed", "-1", "--out", str(kept)]) == 2
    assert kept.is_dir()  # a folder that was there before stays
    capsys.readouterr()


def test_exit_status_of_every_flight_status():
    """6 for the results not to be trusted, 0 for the physical outcomes (said on stderr when not
    a landing), for every status a flight can end with."""
    from rocketjax.cli.shell import flight_exit_code, flight_status_note
    from rocketjax.core.status import STATUS_NAMES

    codes = {name: flight_exit_code(name) for name in STATUS_NAMES.values() if name != "flying"}
    assert codes == {"landed": 0, "no_impact": 0, "impact_powered": 0, "nonfinite": 6,
                     "step_limit": 6, "inaccurate": 6, "orbit": 0, "no_liftoff": 0}
    assert flight_status_note("landed") is None
    for name in codes:
        if name != "landed":
            note = flight_status_note(name)
            assert f"status {name}" in note and ("exit status 6" in note) == (codes[name] == 6)
