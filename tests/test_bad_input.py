"""Bad input never reaches a traceback: exit 2, one line naming the field, nothing written.

One test per category of the validation layers (output paths, checkpoints, Dask, degenerate
values, robot numbers, certificates, manifests, options), then hypothesis fuzzing of each input
kind through the CLI's ``main`` (no traceback, no hang, exit 2 or a normal exit).
"""
from __future__ import annotations

import json
import os
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr.cli import main

WFW = ["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]", "--tension", "1,20",
       "--eps", "0.5", "--quiet"]
SENS = ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45", "--eps", "0.5", "--quiet"]
DGP = ["dgp", "berti2012-ex1", "--taut", "1", "--quiet"]


def one_line_exit_2(capsys, argv, word=None):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, (argv, err)
    assert len(err.splitlines()) == 1 and err.startswith("intervalcdpr: error:"), err
    if word is not None:
        assert word in err, err
    return err


@pytest.fixture()
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ----------------------------------------------------------------------------
# output paths: checked before any computation, nothing written
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("base, option, value, word", [
    (WFW, "--plot", "x.xyz", "unsupported extension"),
    (WFW, "--plot", "missing/x.png", "does not exist"),
    (WFW, "--out", "x.json", "--out"),
    (WFW, "--out", "adir", "is a directory"),
    (WFW, "--certificate", "missing/c.json", "does not exist"),
    (WFW, "--checkpoint", "afile", "not a directory"),
    (SENS, "--bound-plot", "b.txt", "unsupported extension"),
    (SENS, "--out", "missing/m.npz", "does not exist"),
    (DGP, "--json", "adir", "is a directory"),
    (DGP, "--plot", "p.docx", "unsupported extension"),
    (DGP, "--checkpoint", "afile/ck", "is not a directory"),
    (["show", "ipanema1"], "--plot", "missing/r.png", "does not exist"),
    (["demo", "--quiet"], "--json", "missing/d.json", "does not exist"),
])
def test_bad_output_paths_fail_before_computing(in_tmp, capsys, base, option, value, word):
    (in_tmp / "adir").mkdir()
    (in_tmp / "afile").write_text("x")
    before = sorted(os.listdir(in_tmp))
    one_line_exit_2(capsys, base + [option, value], word)
    assert sorted(os.listdir(in_tmp)) == before


def test_two_outputs_on_one_file(in_tmp, capsys):
    one_line_exit_2(capsys, SENS + ["--out", "m.npz", "--certificate", "m.json"], "also the output")


def test_batch_out_onto_a_file(in_tmp, capsys):
    (in_tmp / "m.toml").write_text('[[job]]\nid = "j"\nkind = "dgp"\nrobot = "berti2012-ex1"\ntaut = "1"\n')
    (in_tmp / "out").write_text("x")
    one_line_exit_2(capsys, ["batch", "m.toml", "--out", "out"], "--out")


# ----------------------------------------------------------------------------
# checkpoints through the CLI
# ----------------------------------------------------------------------------

def test_corrupt_checkpoint_through_the_cli(in_tmp, capsys):
    assert main(WFW + ["--checkpoint", "ck"]) == 0
    (in_tmp / "ck" / "meta.json").write_text("{truncated")
    one_line_exit_2(capsys, WFW + ["--checkpoint", "ck"], "--checkpoint")


# ----------------------------------------------------------------------------
# Dask, degenerate values, options
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("argv, word", [
    (DGP + ["--backend", "dask", "--scheduler", "not-an-address"], "--scheduler"),
    (DGP + ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:99999"], "port"),
    (DGP + ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0"], "--connect-timeout"),
    (WFW + ["--domain", "x=[0,0],y=[0,1]"], "--domain"),
    (WFW + ["--orientation", "box:phi=[0,10]", "--orientation-pieces", "0"], "--orientation-pieces"),
    (["wfw", "ipanema1", "--wrench", "box: fz=[-10,-9]", "--tension", "1,3000", "--eps", "0.5",
      "--slice-z", "nan", "--plot", "p.png"], "--slice-z"),
    (WFW + ["--slice-z", "0.5"], "--slice-z"),
    (SENS + ["--domain", "x=[0,0],y=[0,1]"], "--domain"),
    (SENS + ["--orientation", "box:phi=[0,1]"], "--orientation"),
    (["dgp", "planar4-crossed", "--taut", "1,2"], "spatial"),
    (["dgp", "planar4-crossed"], "spatial"),
    (["dgp", "berti2012-ex1", "--lengths", "1e999,1,1"], "--lengths"),
    (["dgp", "berti2012-ex1", "--eps", "nan"], "--eps"),
    (["dgp", "berti2012-ex1", "--tension-max", "inf"], "--tension-max"),
])
def test_bad_values_one_line_exit_2(in_tmp, capsys, argv, word):
    one_line_exit_2(capsys, argv, word)
    assert not (in_tmp / "p.png").exists()


def test_unreachable_scheduler_is_bounded(in_tmp, capsys):
    one_line_exit_2(capsys, DGP + ["--backend", "dask", "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout",
                                   "1"], "cannot connect")


# ----------------------------------------------------------------------------
# robot numbers
# ----------------------------------------------------------------------------

ROBOT = """format = 1
name = "r"
dof = 6
[load]
force = [0, 0, 1]
point = [0, 0, 0]
[[cable]]
base = [{x}, 0, 0]
platform = [0, 0, 0]
length = 2
[[cable]]
base = [0, 3, 0]
platform = [0, 0, 0]
length = 2
[[cable]]
base = [3, 3, 0]
platform = [0, 0, 0]
length = 2
"""


@pytest.mark.parametrize("x", ['"1e999"', '"9**9**9"', '"2**(2**40)"', '"((("', '"x"', '"1/0"', '1e999',
                               '"sqrt(-1)"', '"' + "(" * 200 + "1" + ")" * 200 + '"', '"1' + "0" * 60 + '"'])
def test_bad_robot_numbers(in_tmp, capsys, x):
    (in_tmp / "r.toml").write_text(ROBOT.replace("{x}", x))
    one_line_exit_2(capsys, ["show", "r.toml"], "cable")


# ----------------------------------------------------------------------------
# certificates: malformed is exit 2, failing claims exit 1
# ----------------------------------------------------------------------------

ROOTS = {"format": "intervalcdpr-certificate", "version": 1, "kind": "roots",
         "problems": [{"variables": ["x"], "equations": ["x**2 - 2"],
                       "roots": [{"unique": {"lo": ["0x1.6p+0"], "hi": ["0x1.7p+0"]}}]}]}


def _with(**problem):
    return {**ROOTS, "problems": [{**ROOTS["problems"][0], **problem}]}


@pytest.mark.parametrize("name, data", [
    ("deep", "[" * 100000 + "]" * 100000),
    ("top-list", "[1, 2]"),
    ("huge-hex", _with(roots=[{"unique": {"lo": ["0x1p+2000"], "hi": ["0x1p+2001"]}}])),
    ("no-variables", _with(variables=[], equations=[], roots=[])),
    ("bool-bounds", _with(roots=[{"unique": {"lo": [True], "hi": [True]}}])),
    ("pow-bomb", _with(equations=["x**(9**9**9)"])),
    ("div-zero", _with(equations=["x/0"])),
    ("empty-box", _with(roots=[{"unique": {"lo": ["0x1.7p+0"], "hi": ["0x1.6p+0"]}}])),
    ("attribute", _with(equations=["x.__class__"])),
    ("lambda", _with(equations=["(lambda: 1)()"])),
])
def test_malformed_certificates_exit_2(in_tmp, capsys, name, data):
    (in_tmp / "c.json").write_text(data if isinstance(data, str) else json.dumps(data))
    one_line_exit_2(capsys, ["verify", "c.json"])


def test_failing_claim_exits_1(in_tmp, capsys):
    (in_tmp / "c.json").write_text(json.dumps(_with(roots=[{"unique": {"lo": ["0x1p+1"], "hi": ["0x1.8p+1"]}}])))
    assert main(["verify", "c.json"]) == 1
    (in_tmp / "c.json").write_text(json.dumps(ROOTS))
    assert main(["verify", "c.json"]) == 0


# ----------------------------------------------------------------------------
# fuzzing: every input kind, through main (no traceback, no hang)
# ----------------------------------------------------------------------------

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])
TEXT = st.text(alphabet=string.printable, max_size=60)
JSON_VALUE = st.recursive(st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats() | TEXT,
                          lambda c: st.lists(c, max_size=4) | st.dictionaries(TEXT, c, max_size=4), max_leaves=12)


def _no_traceback(capsys, argv, allowed=(0, 1, 2)):
    try:
        code = main(argv)
    except SystemExit as exc:        # argparse --help and the like
        code = exc.code
    err = capsys.readouterr().err
    assert code in allowed, (argv, err)
    assert "Traceback" not in err, err
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
    return code


@FUZZ
@given(value=st.one_of(TEXT, st.integers(-10**40, 10**40), st.floats(allow_nan=True)),
       field=st.sampled_from(["length", "base", "tension", "force", "dof", "name", "mass_per_length"]))
def test_fuzz_robot_files(tmp_path, capsys, value, field):
    text = ROBOT.replace("{x}", "0")
    toml_value = json.dumps(value) if not (isinstance(value, float) and value != value) else "nan"
    if field == "length":
        text = text.replace("length = 2", f"length = {toml_value}", 1)
    elif field == "base":
        text = text.replace("base = [0, 0, 0]", f"base = [{toml_value}, 0, 0]", 1)
    elif field == "tension":
        text = text.replace("length = 2", f"length = 2\ntension = [0, {toml_value}]", 1)
    elif field == "force":
        text = text.replace("force = [0, 0, 1]", f"force = [0, 0, {toml_value}]")
    elif field == "dof":
        text = text.replace("dof = 6", f"dof = {toml_value}")
    elif field == "name":
        text = text.replace('name = "r"', f"name = {toml_value}")
    else:
        text = text.replace("length = 2", f"length = 2\nmass_per_length = {toml_value}", 1)
    p = tmp_path / "fz.toml"
    p.write_text(text)
    _no_traceback(capsys, ["show", str(p)])


@FUZZ
@given(data=JSON_VALUE, where=st.sampled_from(["top", "problem", "roots", "equations", "variables", "kind"]))
def test_fuzz_certificates(tmp_path, capsys, data, where):
    cert = json.loads(json.dumps(ROOTS))
    if where == "top":
        cert = data
    elif where == "problem":
        cert["problems"] = [data]
    elif where == "kind":
        cert["kind"] = data
    else:
        cert["problems"][0][where] = data
    p = tmp_path / "fz.json"
    try:
        p.write_text(json.dumps(cert, allow_nan=True))
    except (TypeError, ValueError):
        return
    _no_traceback(capsys, ["verify", str(p)])


@FUZZ
@given(key=st.sampled_from(["taut", "lengths", "tension_max", "eps", "sign_free", "time_limit", "grid", "kind",
                            "robot", "id", "wrench", "tension", "domain", "orientation", "sigma_d"]),
       value=JSON_VALUE)
def test_fuzz_manifests(tmp_path, capsys, key, value):
    import tomllib

    job = {"id": "j", "kind": "dgp", "robot": "berti2012-ex1", "taut": "1", "time_limit": 5}
    job[key] = value
    lines = ["[[job]]"]
    for k, v in job.items():
        if v is None:
            continue
        try:
            enc = json.dumps(v, allow_nan=False)
        except (TypeError, ValueError):
            return
        if isinstance(v, dict):
            enc = "{" + ", ".join(f"{json.dumps(a)} = {json.dumps(b)}" for a, b in v.items()) + "}"
        lines.append(f"{k} = {enc}")
    text = "\n".join(lines) + "\n"
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        pass               # malformed TOML is an input too
    m = tmp_path / "m.toml"
    m.write_text(text)
    _no_traceback(capsys, ["batch", str(m), "--out", str(tmp_path / "out"), "--quiet"])


@FUZZ
@given(option=st.sampled_from(["--wrench", "--tension", "--orientation", "--domain", "--eps", "--slice-z",
                               "--orientation-pieces", "--orientation-mode", "--test", "--max-boxes"]),
       value=st.text(alphabet=string.printable.replace("\n", ""), min_size=1, max_size=40))
def test_fuzz_wfw_options(tmp_path, capsys, option, value):
    argv = ["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]", "--tension", "1,20",
            "--eps", "1.0", "--max-boxes", "200", "--quiet"]
    argv += [f"{option}={value}"]
    _no_traceback(capsys, argv)


@FUZZ
@given(option=st.sampled_from(["--lengths", "--taut", "--tension-max", "--eps", "--formulation", "--max-boxes",
                               "--time-limit", "--jobs", "--backend"]),
       value=st.text(alphabet=string.printable.replace("\n", ""), min_size=1, max_size=40))
def test_fuzz_dgp_options(tmp_path, capsys, option, value):
    _no_traceback(capsys, ["dgp", "berti2012-ex1", "--taut", "1", "--max-boxes", "500", "--quiet",
                           f"{option}={value}"])


@FUZZ
@given(option=st.sampled_from(["--sigma-d", "--orientation", "--domain", "--eps", "--index", "--norm",
                               "--max-boxes"]),
       value=st.text(alphabet=string.printable.replace("\n", ""), min_size=1, max_size=40))
def test_fuzz_sensitivity_options(tmp_path, capsys, option, value):
    _no_traceback(capsys, ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "45",
                           "--eps", "0.5", "--max-boxes", "300", "--quiet", f"{option}={value}"])


@FUZZ
@given(value=st.text(alphabet=string.printable.replace("\n", ""), min_size=1, max_size=40))
def test_fuzz_ik_pose(tmp_path, capsys, value):
    _no_traceback(capsys, ["ik", "cogiro", f"--pose={value}", "--quiet"])
