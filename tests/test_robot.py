"""Robot files: exact data, enclosures, validation naming the field."""
from fractions import Fraction

import pytest
import sympy

from intervalcdpr.robot import RobotFileError, builtin_names, load_robot, robot_from_dict


def test_every_shared_case_is_builtin():
    import pathlib

    shared = pathlib.Path(__file__).resolve().parents[2] / "shared" / "cases"
    if not shared.exists():
        pytest.skip("../shared/cases not present next to the checkout")
    names = {p.stem for p in shared.glob("*.toml")}
    assert names <= set(builtin_names())
    for n in names:
        a = load_robot(str(shared / f"{n}.toml"))
        b = load_robot(n)
        assert a.cables == b.cables and a.force == b.force


def test_exact_expressions_are_enclosed_tightly():
    r = load_robot("berti2012-ex1")
    assert r.cables[1].platform[0] == sympy.sqrt(2)
    lo, hi = r.platform_enclosure()
    import mpmath

    with mpmath.workprec(200):
        assert mpmath.mpf(lo[1, 0]) < mpmath.sqrt(2) < mpmath.mpf(hi[1, 0])
    assert hi[1, 0] - lo[1, 0] <= 2.3e-16      # the two floats around sqrt(2)


def test_decimals_are_read_as_written():
    r = load_robot("ipanema2-measured")
    assert r.cables[0].base[0] == sympy.Rational("-4.277")
    lo, hi = r.base_enclosure()
    assert Fraction(lo[0, 0]) < Fraction("-4.277") < Fraction(hi[0, 0])


def base_dict(**over):
    d = {"format": 1, "name": "t", "dof": 6, "cable": [{"base": [0, 0, 0], "platform": [0, 0, 0]}]}
    d.update(over)
    return d


@pytest.mark.parametrize("data, field", [
    (base_dict(format=2), "format"),
    (base_dict(name=""), "name"),
    (base_dict(cable=[{"base": [0, 0, 0]}]), "cable 1: missing key 'platform'"),
    (base_dict(cable=[{"base": [0, 0, 0], "platform": [0, 0, 0], "lenght": 1}]), "cable 1: unknown key 'lenght'"),
    (base_dict(cable=[{"base": [0, 0, 0], "platform": [0, 0, 0], "length": 0}]), "cable 1: length"),
    (base_dict(cable=[{"base": [0, 0, True], "platform": [0, 0, 0]}]), "cable 1: base[2]"),
    (base_dict(cable=[{"base": [0, 0, 0], "platform": [0, 0, 0], "tension": [-1, 2]}]), "cable 1: tension"),
    (base_dict(load={"force": [0, 0]}), "load.force"),
    (base_dict(load={"mass": 3}), "load: unknown key 'mass'"),
])
def test_validation_names_the_field(data, field):
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(data)
    assert field in str(exc.value)
