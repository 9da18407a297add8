"""The DGP equations describe the robot as given: exact coordinates are never rounded to 'nicer' ones."""
import dataclasses

import sympy

from intervalcdpr.robot import load_robot, parse_number
from solvers.formulation import affine_coords, build


def _perturbed_berti():
    r = load_robot("berti2012-ex1")
    point = tuple(parse_number(v, "load.point") for v in ("1/3 + 10**-17", "sqrt(2)/2 + 10**-18", 0))
    return dataclasses.replace(r, point=point)


def test_perturbed_load_point_survives_into_the_equations():
    """Was: affine_coords passed its coefficients through sympy.nsimplify, which turned
    1/3 + 10**-17 into 1/3 and sqrt(2)/2 + 10**-18 into sqrt(2)/2: the equations described
    another robot. At the identity pose (B_i = b_i) the load point must be exactly the given one."""
    r = _perturbed_berti()
    for tension in ((0, 2), None):
        f = build(r, tension=tension)
        ident = {s: v for i in range(3) for s, v in zip(f.point_exprs[i], r.cables[i].platform)}
        g = [sympy.simplify(c.subs(ident)) for c in f.g_expr]
        assert [sympy.simplify(a - b) for a, b in zip(g, r.point)] == [0, 0, 0], g


def test_perturbed_platform_anchor_survives_into_the_rigid_body_coefficients():
    r = load_robot("carricato2012-4cable")
    P = [sympy.Matrix(c.platform) for c in r.cables]
    y = P[3] + sympy.Matrix([sympy.Rational(1, 10 ** 17), sympy.sqrt(2) / 10 ** 18, 0])
    al, be, ga = affine_coords(P[0], P[1], P[2], y)
    back = P[0] + al * (P[1] - P[0]) + be * (P[2] - P[0]) + ga * (P[1] - P[0]).cross(P[2] - P[0])
    assert sympy.simplify(back - y) == sympy.zeros(3, 1)


def test_toml_floats_are_the_shortest_decimal_of_their_double():
    """docs/robot-format.md: a TOML float is the shortest decimal giving its double back; a longer
    decimal goes in a string to be taken digit for digit."""
    import tomllib

    data = tomllib.loads('a = 0.1\nb = 0.10000000000000001\nc = -7.1775\nd = "0.10000000000000001"')
    assert parse_number(data["a"], "a") == sympy.Rational(1, 10)
    assert parse_number(data["b"], "b") == sympy.Rational(1, 10)          # rounded by the parser
    assert parse_number(data["c"], "c") == sympy.Rational(-71775, 10000)
    assert parse_number(data["d"], "d") == sympy.Rational(10000000000000001, 10 ** 17)
