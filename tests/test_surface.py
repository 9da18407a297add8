"""What a user sees: the progress display, option syntax, --help, and the pictures' geometry."""
from __future__ import annotations

import io
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from intervalcdpr.cli import main
from intervalcdpr.cli.progress import ProgressBar
from intervalcdpr.plotting import gravity_frame


def test_progress_names_the_taut_set_summarizes_it_and_moves(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = ProgressBar("dgp", delay=0.0)
    bar.start_set(2, 7, (0, 2))
    shown = []
    for k, vd in enumerate((0.5, 0.999, 1 - 1e-9)):
        bar.last = 0.0
        bar(SimpleNamespace(boxes=100 * (k + 1), rate=1000.0, volume_decided=vd, open_boxes=10 * k))
        shown.append(err.getvalue().split("\r")[-1])
    assert all("taut 1,3 (2/7)" in s for s in shown)
    # the undecided volume keeps moving on a log scale: the bar fills as it shrinks
    assert [s.count("#") for s in shown] == sorted(s.count("#") for s in shown)
    assert shown[0].count("#") < shown[-1].count("#")
    assert "1.0e-09" in shown[-1] and "20 open" in shown[-1]
    bar.end_set(SimpleNamespace(status="complete", accepted=6, undecided=0, boxes=79876, time=4.2))
    assert err.getvalue().endswith("dgp taut 1,3 (2/7): complete, 6 equilibria, 79,876 boxes, 4.20 s\n")
    bar.last = 0.0
    bar(SimpleNamespace(boxes=1, rate=1.0, volume_decided=0.0))
    assert err.getvalue().split("\r")[-1].startswith("dgp taut 1,3 (2/7) [")
    bar.done()
    assert err.getvalue().rstrip(" ").endswith("\r")      # the line is erased at the end


def test_quiet_progress_writes_nothing(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = ProgressBar("dgp", quiet=True, delay=0.0)
    bar.start_set(1, 1, (0,))
    bar(SimpleNamespace(boxes=1, rate=1.0, volume_decided=0.5))
    bar.end_set(SimpleNamespace(status="complete", accepted=0, undecided=0, boxes=0, time=0.0))
    bar.done()
    assert err.getvalue() == ""


def test_dgp_prints_one_summary_line_per_taut_set(tmp_path, capsys):
    assert main(["dgp", "berti2012-ex1", "--taut", "1;2;3"]) == 0
    err = capsys.readouterr().err.replace("\r", "\n")
    lines = [ln for ln in err.splitlines() if ln.startswith("dgp taut") and "): " in ln]
    assert [ln.split(":")[0] for ln in lines] == ["dgp taut 1 (1/3)", "dgp taut 2 (2/3)", "dgp taut 3 (3/3)"]


@pytest.mark.parametrize("argv", [
    ["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]", "--tension", "1,20",
     "--orientation", "-10", "--eps", "0.5", "--quiet"],
    ["wfw", "planar4-crossed", "--wrench", "box: fx=[-5,5], fy=[-5,5], mz=[-1,1]", "--tension", "1,20",
     "--orientation", "fixed:-10", "--eps", "0.5", "--quiet"],
    ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "fixed:-10", "--eps", "0.5",
     "--quiet"],
    ["sensitivity", "khalilpour2012-3rpr", "--sigma-d", "0.35", "--orientation", "-10", "--eps", "0.5", "--quiet"],
])
def test_one_orientation_syntax_and_negative_values(argv):
    assert main(argv) == 0


def test_negative_tension_is_read_as_a_value_and_refused_by_name(capsys):
    assert main(["wfw", "planar4-crossed", "--wrench", "box: fx=0", "--tension", "-1,5"]) == 2
    assert "--tension: tmin must be >= 0" in capsys.readouterr().err


def test_help_states_exit_codes_and_options():
    out = " ".join(subprocess.run([sys.executable, "-m", "intervalcdpr.cli", "verify", "--help"],
                                  capture_output=True, text=True).stdout.split())
    assert "Exit status" in out and "malformed" in out and "the certificate" in out
    out = " ".join(subprocess.run([sys.executable, "-m", "intervalcdpr.cli", "--help"], capture_output=True,
                                  text=True).stdout.split())
    assert "orientation box" in out
    out = " ".join(subprocess.run([sys.executable, "-m", "intervalcdpr.cli", "dgp", "--help"],
                                  capture_output=True, text=True).stdout.split())
    assert "--backend loky" in out and "--connect-timeout" in out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3).filter(lambda f: np.linalg.norm(f) > 1e-3))
def test_gravity_frame_is_a_rotation_putting_the_load_down(force):
    V = gravity_frame(force)
    assert np.allclose(V @ V.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(V), 1.0)
    d = V @ (np.asarray(force) / np.linalg.norm(force))
    assert np.allclose(d, [0, 0, -1], atol=1e-9)


def test_equilibria_picture(tmp_path):
    out = tmp_path / "eq.png"
    assert main(["dgp", "berti2012-ex1", "--taut", "1,2,3", "--quiet", "--plot", str(out)]) == 0
    import matplotlib.image

    img = matplotlib.image.imread(str(out))
    assert img.shape[1] > 900 and img.shape[0] > 600           # six panels, not one crowded view
