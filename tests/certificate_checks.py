"""Helpers shared by the paving-certificate tests: copying, hex coding, and the rejection check."""
from __future__ import annotations

import json

import numpy as np

from certify.certificates import verify


def copy(c: dict) -> dict:
    return json.loads(json.dumps(c))


def hexes(v) -> list[str]:
    return [float(t).hex() for t in v]


def floats(v) -> np.ndarray:
    return np.array([float.fromhex(t) for t in v])


def not_proven(cert: dict, claim: str | None = None):
    """Assert that ``verify`` rejects ``cert`` with a "NOT proven" line (for a ``claim`` box if given)."""
    v = verify(cert)
    assert not v.ok
    bad = [ln for ln in v.lines if "NOT proven (" in ln]
    assert bad, v.lines
    if claim:
        assert any(ln.strip().startswith(claim) for ln in bad), bad
    return v


def enlarged_boxes_rejected(cert0: dict, domain) -> None:
    """Assert that the first box of each claim, enlarged to the whole ``domain`` (lo, hi), is not proven."""
    for claim in ("inner", "outer"):
        cert = copy(cert0)
        k = next(i for i, b in enumerate(cert["boxes"]) if b["claim"] == claim)
        cert["boxes"] = [cert["boxes"][k]]
        cert["boxes"][0]["lo"], cert["boxes"][0]["hi"] = hexes(domain[0]), hexes(domain[1])
        not_proven(cert, claim)
