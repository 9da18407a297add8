"""The robot of a paving certificate in arb: anchors read from exact expressions, rotations, squares.

Shared by the certificate kinds about cable robots (:mod:`certify.wfw_certificate`,
:mod:`certify.sensitivity_certificate`); proof tier only (python-flint arb, nothing of the float
solver tier). Every function returns enclosures: the exact value lies in the balls returned.
"""
from __future__ import annotations

from flint import arb

from intervalcdpr.certificate import CertificateError, arb_constants, read_field


def read_anchors(rb: dict, d: int, at_least: int, noun: str = "cable") -> tuple[list, list]:
    """The base and platform anchors ``a_j``, ``b_j`` (lists of ``d`` arb balls) of ``robot``:
    exact constant expressions, one row of each per cable, at least ``at_least`` cables."""
    base, plat = read_field(rb, "base", "robot"), read_field(rb, "platform", "robot")
    if not isinstance(base, list) or not isinstance(plat, list) or len(base) != len(plat) or len(base) < at_least:
        raise CertificateError(f"robot.base, robot.platform: expected one anchor per {noun} (at least {at_least})")
    m = len(base)
    items = []
    for key, rows in (("base", base), ("platform", plat)):
        for j, row in enumerate(rows):
            if not isinstance(row, list) or len(row) != d or not all(isinstance(t, str) for t in row):
                raise CertificateError(f"robot.{key}[{j}]: expected {d} expressions (strings)")
            items.extend((t, f"robot.{key}[{j}][{k}]") for k, t in enumerate(row))
    vals = arb_constants(items)
    return [vals[j * d:(j + 1) * d] for j in range(m)], [vals[(m + j) * d:(m + j + 1) * d] for j in range(m)]


def arb_square(t):
    """Enclosure of ``{v^2 : v in t}`` (``[0, |t|^2]`` when ``t`` may contain 0)."""
    lo, hi = t.abs_lower(), t.abs_upper()
    return (lo * lo).union(hi * hi) if not t.contains(0) else arb(0).union(hi * hi)


def arb_rotation(angles_deg: list) -> list:
    """The rotation matrix (lists of arb balls) of angles in degrees (floats or arb balls): planar
    ``[phi]`` gives the 2 x 2 rotation, spatial ``[rx, ry, rz]`` gives ``R = Rz(rz) Ry(ry) Rx(rx)``;
    for balls of angles, an enclosure of every rotation of the balls."""
    cs = []
    for deg in angles_deg:
        t = arb(deg) * arb.pi() / 180
        cs.append((t.cos(), t.sin()))
    if len(cs) == 1:
        (c, s), = cs
        return [[c, -s], [s, c]]
    zero, one = arb(0), arb(1)
    (cx, sx), (cy, sy), (cz, sz) = cs
    Rx = [[one, zero, zero], [zero, cx, -sx], [zero, sx, cx]]
    Ry = [[cy, zero, sy], [zero, one, zero], [-sy, zero, cy]]
    Rz = [[cz, -sz, zero], [sz, cz, zero], [zero, zero, one]]

    def mul(P, Q):
        return [[sum((P[i][k] * Q[k][j] for k in range(3)), zero) for j in range(3)] for i in range(3)]
    return mul(Rz, mul(Ry, Rx))
