"""The command line: bad input gives one line and exit 2; the demo and JSON outputs work."""
import json
import subprocess
import sys

import pytest

from intervalcdpr.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "intervalcdpr.cli", *args], capture_output=True, text=True,
                          timeout=600)


BAD_ROBOT_FILES = {
    "malformed.toml": "format = 1\nname = [\n",
    "unknown_key.toml": 'format = 1\nname = "r"\ndof = 6\ncolour = "red"\n[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\n',
    "no_cables.toml": 'format = 1\nname = "r"\ndof = 6\n',
    "nan.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[nan,0,0]\nplatform=[0,0,0]\n',
    "short_vector.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[0,0]\nplatform=[0,0,0]\n',
    "negative_length.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\nlength=-1\n',
    "bad_tension.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\ntension=[3,1]\n',
    "bad_expr.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=["__import__(1)",0,0]\nplatform=[0,0,0]\n',
    "bad_dof.toml": 'format = 1\nname = "r"\ndof = 4\n[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\n',
    "coincident.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\n'
                       '[[cable]]\nbase=[0,0,0]\nplatform=[0,0,0]\n',
    "missing_platform.toml": 'format = 1\nname = "r"\ndof = 6\n[[cable]]\nbase=[0,0,0]\n',
    "bad.json": '{"format": 1, "name": "r", "dof": 6, "cable": [{"base": [0, 0, "x"], "platform": [0, 0, 0]}]}',
}


@pytest.mark.parametrize("name", sorted(BAD_ROBOT_FILES))
def test_bad_robot_file_one_line_exit_2(tmp_path, name, capsys):
    p = tmp_path / name
    p.write_text(BAD_ROBOT_FILES[name])
    code = main(["show", str(p)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("intervalcdpr: error:")


@pytest.mark.parametrize("args, word", [
    (["show", "no-such-robot"], "no such built-in robot"),
    (["dgp", "berti2012-ex1", "--lengths", "1,2"], "--lengths"),
    (["dgp", "berti2012-ex1", "--lengths", "1,nan,2"], "--lengths"),
    (["dgp", "berti2012-ex1", "--lengths", "1,-2,2"], "--lengths"),
    (["dgp", "berti2012-ex1", "--lengths", "0,1,1"], "--lengths"),
    (["dgp", "berti2012-ex1", "--lengths", "0.1,0.1,0.1"], "lengths"),
    (["dgp", "berti2012-ex1", "--taut", "1,7"], "--taut"),
    (["dgp", "berti2012-ex1", "--tension-max", "-1"], "--tension-max"),
    (["dgp", "berti2012-ex1", "--backend", "dask"], "--scheduler"),
    (["dgp", "berti2012-ex1", "--jobs", "0"], "--jobs"),
    (["dgp", "berti2012-ex1", "--time-limit", "0"], "--time-limit"),
    (["dgp", "berti2012-ex1", "--max-boxes", "0"], "--max-boxes"),
    (["dgp", "ipanema1"], "length"),
    (["nosuchcommand"], "invalid choice"),
])
def test_bad_arguments_one_line_exit_2(args, word, capsys):
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and word in err


def test_unreadable_file_exit_2(tmp_path, capsys):
    d = tmp_path / "dir.toml"
    d.mkdir()
    assert main(["show", str(d)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_version_and_help():
    r = run_cli("--version")
    assert r.returncode == 0 and "intervalcdpr" in r.stdout
    r = run_cli("dgp", "--help")
    assert r.returncode == 0 and "Example:" in r.stdout


def test_robots_lists_every_builtin(capsys):
    from intervalcdpr.robot import builtin_names

    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for n in builtin_names():
        assert n in out


def test_demo_certifies_the_point_mass_equilibrium(tmp_path, capsys):
    out = tmp_path / "demo.json"
    assert main(["demo", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["complete"] is True
    assert len(data["solutions"]) == 1 and data["solutions"][0]["certified"] is True
    x = data["solutions"][0]["x"]
    # the point of the three spheres below the anchors: exact x = 45/16, y = 55/12
    assert abs(x[0] - 45 / 16) < 1e-12 and abs(x[1] - 55 / 12) < 1e-12
    lo, hi = data["solutions"][0]["exist"]
    assert lo[0] <= 45 / 16 <= hi[0] and lo[1] <= 55 / 12 <= hi[1]


def test_dgp_time_limit_reports_incomplete_json(tmp_path, capsys):
    out = tmp_path / "dgp.json"
    code = main(["dgp", "berti2012-ex1", "--taut", "1,2,3", "--time-limit", "0.2", "--quiet", "--json", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    for key in ("robot", "lengths", "complete", "equilibria", "undecided", "stats"):
        assert key in data
    assert data["complete"] is False
    assert data["robot"] == "berti2012-ex1" and data["lengths"] == [7.5, 10.0, 9.5]
