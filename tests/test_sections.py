"""Parsing and validation of [atmosphere], [aerodynamics] and [wind] (rocketjax.sections): good
inputs inline and from CSV, every class of bad input with its one-line message, and the helpers
for the rules across sections."""

import hashlib

import numpy as np
import pytest

from rocketjax.scenario import sections as sec
from rocketjax.scenario.loader import ScenarioError

ATM = {"model": "table", "altitude_m": [0.0, 1000.0, 5000.0],
       "density_kgpm3": [1.2, 1.1, 0.7], "temperature_k": [288.0, 281.0, 255.0]}
WIND = {"altitude_m": [0.0, 1000.0, 5000.0, 10000.0], "east_mps": [3.0, 8.0, 15.0, 30.0],
        "north_mps": [0.0, -2.0, 4.0, 10.0]}
AERO = {"mach": [0.0, 0.8, 1.05, 1.3, 3.0], "cd": [0.30, 0.32, 0.48, 0.42, 0.30]}


def _message(fn, *args):
    with pytest.raises(ScenarioError) as info:
        fn(*args)
    text = str(info.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def _with(base, **changes):
    out = dict(base)
    for k, v in changes.items():
        if v is None:
            out.pop(k, None)
        else:
            out[k] = v
    return out


# --------------------------------------------------------------------------------------------
# Good inputs
# --------------------------------------------------------------------------------------------


def test_defaults_and_inline():
    assert sec.parse_atmosphere("<dict>", None) == sec.AtmosphereSpec(model="glenn")
    assert sec.parse_aerodynamics("<dict>", None) is None
    assert sec.parse_wind("<dict>", None) is None
    a = sec.parse_atmosphere("<dict>", {"model": "ussa1976", "density_scale": 1.05})
    assert (a.model, a.density_scale, a.altitude_m, a.n_rows) == ("ussa1976", 1.05, None, 0)
    t = sec.parse_atmosphere("<dict>", _with(ATM, density_scale=2))
    assert t.n_rows == 3 and t.density_scale == 2.0 and t.temperature_k.dtype == np.float64
    with pytest.raises(ValueError):
        t.altitude_m[0] = 5.0  # read-only
    aero = sec.parse_aerodynamics("<dict>", AERO)
    assert aero.n_nodes == 5 and aero.cd[2] == 0.48
    w = sec.parse_wind("<dict>", WIND)
    assert (w.n_nodes, w.n_members, w.ensemble) == (4, 1, False)
    assert w.east_mps.shape == (1, 4) and w.profile(0)[1][1] == -2.0
    # round trips, equality and hashing on content
    for spec, parse in ((t, sec.parse_atmosphere), (aero, sec.parse_aerodynamics),
                        (w, sec.parse_wind)):
        again = parse("<dict>", spec.to_dict())
        assert again == spec and hash(again) == hash(spec)
    assert sec.parse_atmosphere("<dict>", _with(ATM, density_scale=3)) != t
    atm, aer, wnd = sec.parse_air_sections("<dict>", {"atmosphere": ATM, "wind": WIND})
    assert atm == sec.parse_atmosphere("<dict>", ATM) and aer is None and wnd == w


def test_csv_files(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    atm_csv = data / "atm.csv"
    atm_csv.write_text("\ufeff# a sounding\n\ntemperature_k, altitude_m ,density_kgpm3\n"
                       "288,0,1.2\n# comment\n281,1000,1.1\n255,5000,0.7\n", encoding="utf-8")
    scenario = tmp_path / "scenario.toml"
    t = sec.parse_atmosphere(str(scenario), {"model": "table", "file": "data/atm.csv"})
    assert t == sec.parse_atmosphere("<dict>", ATM)
    (rec,) = t.files
    assert rec.section == "atmosphere" and rec.path == str(atm_csv)
    assert rec.sha256 == hashlib.sha256(atm_csv.read_bytes()).hexdigest()
    # explicit base_dir, absolute paths
    t2 = sec.parse_atmosphere("<dict>", {"model": "table", "file": "atm.csv"}, base_dir=data)
    t3 = sec.parse_atmosphere("<dict>", {"model": "table", "file": str(atm_csv)})
    assert t2 == t == t3
    (tmp_path / "aero.csv").write_text("mach,cd\n0,0.3\n0.8,0.32\n1.05,0.48\n1.3,0.42\n3,0.3\n")
    assert sec.parse_aerodynamics(str(scenario), {"file": "aero.csv"}) == sec.parse_aerodynamics(
        "<dict>", AERO)
    (tmp_path / "wind.csv").write_text("altitude_m,east_mps,north_mps\n0,3,0\n1000,8,-2\n"
                                       "5000,15,4\n10000,30,10\n")
    w = sec.parse_wind(str(scenario), {"file": "wind.csv"})
    assert w == sec.parse_wind("<dict>", WIND) and w.files[0].section == "wind"


def test_ensembles(tmp_path):
    # rows of the members interleaved, member 1 before member 0 on some altitudes
    (tmp_path / "ens.csv").write_text(
        "member,altitude_m,east_mps,north_mps\n1,0,1,2\n0,0,3,4\n0,1000,5,6\n1,1000,7,8\n"
        "2,0,0,0\n2,1000,1,1\n")
    w = sec.parse_wind(str(tmp_path / "s.toml"), {"file": "ens.csv"})
    assert w.ensemble and w.n_members == 3 and w.n_nodes == 2
    np.testing.assert_array_equal(w.east_mps, [[3, 5], [1, 7], [0, 1]])
    np.testing.assert_array_equal(w.north_mps, [[4, 6], [2, 8], [0, 1]])
    inline = sec.parse_wind("<dict>", w.to_dict())
    assert inline == w and inline.ensemble
    # a member column with a single member is an ensemble of one
    (tmp_path / "one.csv").write_text("altitude_m,east_mps,north_mps,member\n0,1,2,0\n10,3,4,0\n")
    one = sec.parse_wind(str(tmp_path / "s.toml"), {"file": "one.csv"})
    assert one.ensemble and one.n_members == 1
    assert one != sec.parse_wind("<dict>", {"altitude_m": [0, 10], "east_mps": [1, 3],
                                            "north_mps": [2, 4]})


# --------------------------------------------------------------------------------------------
# Bad inputs, inline: (section parser, table, expected message fragment)
# --------------------------------------------------------------------------------------------

BAD_INLINE = [
    ("atmosphere", 5, "[atmosphere] must be a table, got integer 5"),
    ("atmosphere", {"modle": "table"}, "unknown key [atmosphere] modle (did you mean model?)"),
    ("atmosphere", {"model": 3}, "[atmosphere] model must be a string"),
    ("atmosphere", {"model": "ussa"},
     '[atmosphere] model = "ussa" is not a model (one of glenn, ussa1976, table) (did you mean '
     "ussa1976?)"),
    ("atmosphere", {"density_scale": "1"}, '[atmosphere] density_scale must be a number, got string "1"'),
    ("atmosphere", {"density_scale": True}, "[atmosphere] density_scale must be a number, got boolean"),
    ("atmosphere", {"density_scale": -0.1}, "[atmosphere] density_scale = -0.1 must be >= 0"),
    ("atmosphere", {"density_scale": float("nan")}, "[atmosphere] density_scale must be finite, got nan"),
    ("atmosphere", {"model": "table"}, '[atmosphere] model = "table" needs file or altitude_m, '
     "density_kgpm3, temperature_k (missing altitude_m, density_kgpm3, temperature_k)"),
    ("atmosphere", _with(ATM, model=None), '[atmosphere] altitude_m is only for model = "table" '
     '(model is "glenn")'),
    ("atmosphere", {"model": "ussa1976", "file": "x.csv"}, "[atmosphere] file is only for model"),
    ("atmosphere", _with(ATM, file="x.csv"), "[atmosphere] give the rows either in file or as"),
    ("atmosphere", _with(ATM, altitude_m=[0.0, 1000.0, 1000.0]),
     "[atmosphere] altitude_m must be strictly increasing: altitude_m[2] = 1000 follows "
     "altitude_m[1] = 1000"),
    ("atmosphere", _with(ATM, altitude_m=[0.0, 2000.0, 1000.0]), "strictly increasing"),
    ("atmosphere", _with(ATM, density_kgpm3=[1.2, 1.1]),
     "[atmosphere] altitude_m, density_kgpm3, temperature_k must have equal lengths (altitude_m "
     "has 3, density_kgpm3 has 2, temperature_k has 3)"),
    ("atmosphere", {"model": "table", "altitude_m": [0.0], "density_kgpm3": [1.0],
                    "temperature_k": [288.0]}, "[atmosphere] altitude_m needs at least 2 rows, got 1"),
    ("atmosphere", _with(ATM, density_kgpm3=[1.2, float("nan"), 0.7]),
     "[atmosphere] density_kgpm3[1] must be finite, got nan"),
    ("atmosphere", _with(ATM, altitude_m=[0.0, 1000.0, float("inf")]),
     "[atmosphere] altitude_m[2] must be finite, got inf"),
    ("atmosphere", _with(ATM, density_kgpm3=[1.2, -1.0, 0.7]),
     "[atmosphere] density_kgpm3[1] = -1 must be > 0"),
    ("atmosphere", _with(ATM, density_kgpm3=[1.2, 0.0, 0.7]), "density_kgpm3[1] = 0 must be > 0"),
    ("atmosphere", _with(ATM, temperature_k=[288.0, -5.0, 255.0]),
     "[atmosphere] temperature_k[1] = -5 must be > 0"),
    ("atmosphere", _with(ATM, altitude_m=[0.0, "1000", 2000.0]),
     '[atmosphere] altitude_m[1] must be a number, got string "1000"'),
    ("atmosphere", _with(ATM, altitude_m=5),
     "[atmosphere] altitude_m must be an array of numbers, got integer 5"),
    ("atmosphere", {"model": "table", "file": 5}, "[atmosphere] file must be a file name (a string)"),
    ("aerodynamics", {}, "[aerodynamics] needs file or mach and cd (missing mach, cd)"),
    ("aerodynamics", {"mach": [0, 1]}, "(missing cd)"),
    ("aerodynamics", _with(AERO, cdd=1), "unknown key [aerodynamics] cdd (did you mean cd?)"),
    ("aerodynamics", _with(AERO, mach=[0.0, 0.8, 0.8, 1.3, 3.0]),
     "[aerodynamics] mach must be strictly increasing: mach[2] = 0.8 follows mach[1] = 0.8"),
    ("aerodynamics", _with(AERO, mach=[-0.1, 0.8, 1.05, 1.3, 3.0]),
     "[aerodynamics] mach[0] = -0.1 must be >= 0"),
    ("aerodynamics", _with(AERO, cd=[0.3, 0.32, -0.01, 0.42, 0.3]),
     "[aerodynamics] cd[2] = -0.01 must be >= 0"),
    ("aerodynamics", _with(AERO, cd=[0.3, 0.32]), "[aerodynamics] mach, cd must have equal lengths"),
    ("aerodynamics", {"mach": [1.0], "cd": [0.3]}, "[aerodynamics] mach needs at least 2 nodes, got 1"),
    ("aerodynamics", _with(AERO, cd=[0.3, 0.32, float("nan"), 0.42, 0.3]),
     "[aerodynamics] cd[2] must be finite"),
    ("aerodynamics", _with(AERO, file="a.csv"), "[aerodynamics] give the table either in file"),
    ("wind", [1, 2], "[wind] must be a table, got array"),
    ("wind", {}, "[wind] needs file or altitude_m, east_mps, north_mps (missing altitude_m, "
     "east_mps, north_mps)"),
    ("wind", _with(WIND, east=1), "unknown key [wind] east (did you mean east_mps?)"),
    ("wind", _with(WIND, altitude_m=[-1.0, 1000.0, 5000.0, 10000.0]),
     "[wind] altitude_m[0] = -1 must be >= 0"),
    ("wind", _with(WIND, altitude_m=[0.0, 1000.0, 500.0, 10000.0]),
     "[wind] altitude_m must be strictly increasing: altitude_m[2] = 500 follows altitude_m[1] = 1000"),
    ("wind", _with(WIND, north_mps=[0.0, 1.0]), "[wind] altitude_m, east_mps, north_mps must have "
     "equal lengths (altitude_m has 4, east_mps has 4, north_mps has 2)"),
    ("wind", {"altitude_m": [0.0], "east_mps": [1.0], "north_mps": [1.0]},
     "[wind] altitude_m needs at least 2 nodes, got 1"),
    ("wind", _with(WIND, east_mps=[3.0, float("nan"), 1.0, 1.0]),
     "[wind] east_mps[1] must be finite, got nan"),
    ("wind", _with(WIND, east_mps=[3.0, None, 1.0, 1.0]), "[wind] east_mps[1] must be a number"),
    ("wind", _with(WIND, file="w.csv"), "[wind] give the profile either in file or as"),
    ("wind", _with(WIND, east_mps=[[1, 2, 3, 4], [1, 2, 3]], north_mps=[[0] * 4, [0] * 4]),
     "[wind] east_mps[1] (member 1) has 3 values, altitude_m has 4"),
    ("wind", _with(WIND, east_mps=[[1, 2, 3, 4]], north_mps=[0, 0, 0, 0]),
     "[wind] north_mps must be an array of per-member arrays"),
    ("wind", _with(WIND, east_mps=[[1, 2, 3, 4], [1, 2, 3, 4]], north_mps=[[0] * 4]),
     "[wind] east_mps has 2 members, north_mps has 1"),
    ("wind", _with(WIND, east_mps=[[1, 2, float("inf"), 4]], north_mps=[[0] * 4]),
     "[wind] east_mps[0][2] must be finite, got inf"),
]

_PARSERS = {"atmosphere": sec.parse_atmosphere, "aerodynamics": sec.parse_aerodynamics,
            "wind": sec.parse_wind}


@pytest.mark.parametrize("section,table,expected", BAD_INLINE,
                         ids=[f"{s}-{i}" for i, (s, _, _) in enumerate(BAD_INLINE)])
def test_bad_inline(section, table, expected):
    text = _message(_PARSERS[section], "scn.toml", table)
    assert text.startswith("scn.toml: ")
    assert expected in text, text


# --------------------------------------------------------------------------------------------
# Bad CSV files: (section, extra keys, file text, message fragment); source is the CSV
# --------------------------------------------------------------------------------------------

H_ATM = "altitude_m,density_kgpm3,temperature_k\n"
H_WIND = "altitude_m,east_mps,north_mps,member\n"

BAD_CSV = [
    ("atmosphere", H_ATM.replace(",temperature_k", "") + "0,1.2\n1000,1.1\n",
     "line 1: missing column temperature_k (expected altitude_m,density_kgpm3,temperature_k) "
     "([atmosphere] file)"),
    ("atmosphere", "altitude_m\n0\n", "line 1: missing columns density_kgpm3, temperature_k"),
    ("atmosphere", H_ATM.replace("temperature_k", "temperature") + "0,1.2,288\n",
     'line 1: unknown column "temperature" (did you mean temperature_k?)'),
    ("atmosphere", "altitude_m,altitude_m,density_kgpm3,temperature_k\n",
     "line 1: column altitude_m appears twice"),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,abc,281\n",
     'line 3: density_kgpm3 = "abc" is not a number ([atmosphere] file)'),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,,281\n", "line 3: density_kgpm3 = empty is not a number"),
    ("atmosphere", H_ATM + "0,1.2,288\n# note\n1000,1.1\n", "line 4: 2 fields, the header on line 1 has 3"),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,1.1,281\n500,1.0,280\n",
     "line 4: altitude_m = 500 must be greater than 1000 on line 3 (strictly increasing)"),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,nan,281\n", "line 3: density_kgpm3 must be finite, got nan"),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,-1.1,281\n", "line 3: density_kgpm3 = -1.1 must be > 0"),
    ("atmosphere", H_ATM + "0,1.2,288\n1000,1.1,-281\n", "line 3: temperature_k = -281 must be > 0"),
    ("atmosphere", H_ATM + "0,1.2,288\n", "needs at least 2 rows, got 1 ([atmosphere] file)"),
    ("atmosphere", "# nothing\n\n", "no header line (expected altitude_m,density_kgpm3,temperature_k)"),
    ("aerodynamics", "mach,cd\n0,0.3\n1,-0.2\n", "line 3: cd = -0.2 must be >= 0 ([aerodynamics] file)"),
    ("aerodynamics", "mach,cd\n0,0.3\n0,0.2\n", "line 3: mach = 0 must be greater than 0 on line 2"),
    ("aerodynamics", "mach\n0\n1\n", "line 1: missing column cd"),
    ("wind", H_WIND.replace(",member", "") + "0,1,1\n-5,1,1\n", "line 3: altitude_m = -5 must be >= 0"),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,x\n", 'line 3: member = "x" must be an integer (0, 1, ...)'),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,1.5\n", 'line 3: member = "1.5" must be an integer'),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,-1\n", "line 3: member = -1 must be >= 0"),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,0\n0,1,1,2\n10,1,1,2\n",
     "members must be numbered 0..2 without gaps: member 1 has no rows"),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,0\n0,1,1,1\n12,1,1,1\n",
     "line 5: member 1 altitude_m = 12 differs from member 0's 10 (line 3): every member must have "
     "the same altitudes ([wind] file)"),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,0\n0,1,1,1\n",
     "member 1 has 1 rows, member 0 has 2: every member must have the same altitudes"),
    ("wind", H_WIND + "0,1,1,0\n10,1,1,0\n10,1,1,1\n0,1,1,1\n",
     "line 5: altitude_m = 0 must be greater than 10 on line 4"),
    ("wind", H_WIND + "0,1,1,0\n0,1,1,1\n10,1,1,1\n", "member 0 needs at least 2 rows, got 1"),
    ("wind", H_WIND.replace("member", "membr") + "0,1,1,0\n",
     'unknown column "membr" (did you mean member?)'),
    ("wind", H_WIND.replace(",member", "") + "0,1,1\n10,1,inf\n",
     "line 3: north_mps must be finite, got inf"),
]


@pytest.mark.parametrize("section,text,expected", BAD_CSV,
                         ids=[f"{s}-{i}" for i, (s, _, _) in enumerate(BAD_CSV)])
def test_bad_csv(tmp_path, section, text, expected):
    path = tmp_path / "f.csv"
    path.write_text(text)
    table = {"file": "f.csv"}
    if section == "atmosphere":
        table["model"] = "table"
    msg = _message(_PARSERS[section], str(tmp_path / "s.toml"), table)
    assert msg.startswith(f"{path}: "), msg
    assert expected in msg, msg


def test_bad_files(tmp_path):
    src = str(tmp_path / "s.toml")
    msg = _message(sec.parse_wind, src, {"file": "missing.csv"})
    assert msg == f'{src}: [wind] file = "missing.csv": no such file ({tmp_path / "missing.csv"})'
    (tmp_path / "d").mkdir()
    assert "is a directory" in _message(sec.parse_aerodynamics, src, {"file": "d"})
    (tmp_path / "bin.csv").write_bytes(b"mach,cd\n\xff\xfe\n")
    assert "not UTF-8 text" in _message(sec.parse_aerodynamics, src, {"file": "bin.csv"})


# --------------------------------------------------------------------------------------------
# Rules across sections and the lift-off helpers
# --------------------------------------------------------------------------------------------


def test_cross_section_rules():
    aero = sec.parse_aerodynamics("<dict>", AERO)
    wind = sec.parse_wind("<dict>", WIND)
    ens = sec.parse_wind("<dict>", _with(WIND, east_mps=[WIND["east_mps"]] * 2,
                                         north_mps=[WIND["north_mps"]] * 2))
    sec.check_vehicle_cd("s", {"cd": 0.3}, None)
    sec.check_vehicle_cd("s", {"reference_area_m2": 1.0}, aero)
    assert "[vehicle] cd and [aerodynamics] both give the drag coefficient" in _message(
        sec.check_vehicle_cd, "s", {"cd": 0.3}, aero)
    sec.check_dispersion_keys("s", {"cd": 0.003, "wind_scale": 0.1}, None, wind)
    sec.check_dispersion_keys("s", {"cd_scale": 0.01, "wind_member": "uniform"}, aero, ens)
    assert "[dispersion] cd cannot be dispersed with [aerodynamics]" in _message(
        sec.check_dispersion_keys, "s", {"cd": 0.003}, aero, None)
    assert "there is no [wind] section" in _message(
        sec.check_dispersion_keys, "s", {"wind_member": "uniform"}, None, None)
    assert "[wind] is a single profile" in _message(
        sec.check_dispersion_keys, "s", {"wind_member": "uniform"}, None, wind)
    assert '[dispersion] wind_member must be "uniform", got float 0.5' in _message(
        sec.check_dispersion_keys, "s", {"wind_member": 0.5}, None, ens)
    assert "[dispersion] wind_direction_deg needs a [wind] section" in _message(
        sec.check_dispersion_keys, "s", {"wind_direction_deg": 10.0}, None, None)
    assert sec.default_dispersion(None) == {"azimuth_deg": 0.05, "elevation_deg": 0.01, "cd": 0.003}
    assert sec.default_dispersion(aero) == {"azimuth_deg": 0.05, "elevation_deg": 0.01,
                                            "cd_scale": 0.01}


def test_wind_at_altitude_and_liftoff():
    w = sec.parse_wind("<dict>", _with(WIND, east_mps=[WIND["east_mps"], [10.0, 0, 0, 0]],
                                       north_mps=[WIND["north_mps"], [0.0] * 4]))
    e, n = sec.wind_at_altitude(w, [500.0, -10.0, 2e4], member=0)
    np.testing.assert_allclose(e, [5.5, 3.0, 30.0])
    np.testing.assert_allclose(n, [-1.0, 0.0, 10.0])
    e, n = sec.wind_at_altitude(w, 0.0, member=1, scale=0.5, direction_deg=90.0)
    assert float(e) == pytest.approx(0.0, abs=1e-12) and float(n) == pytest.approx(-5.0)
    launch = {"speed_mps": 10.0, "azimuth_deg": 90.0, "elevation_deg": 0.0, "altitude_m": 0.0}
    sec.check_liftoff("s", launch, w, member=0)  # 7 m/s relative to a 3 m/s tail wind
    sec.check_liftoff("s", launch, None)
    msg = _message(sec.check_liftoff, "s", launch, w, 1)  # a 10 m/s tail wind: air speed 0
    assert "under 1 m/s" in msg and msg.startswith("s: [launch] speed_mps = 10")
    assert sec.liftoff_problem(0.5, 0.0, 90.0, 0.0, 0.0).startswith(
        "the launch velocity relative to the air is 0.5 m/s")
    assert sec.liftoff_problem(10.0, 0.0, 60.0, 0.0, 0.0) is None
    bad = sec.liftoff_invalid(np.array([10.0, 10.0, 0.9, 10.0]), 90.0, np.array([0, 0, 90, 10.0]),
                              np.array([3.0, 10.0, 0.0, np.nan]), 0.0)
    assert bad.tolist() == [False, True, True, True]
    vel = sec.liftoff_air_velocity_enu(10.0, 90.0, 30.0, 2.0, 1.0)
    np.testing.assert_allclose(vel, [10 * np.cos(np.pi / 6) - 2.0, -1.0, 5.0], atol=1e-12)
