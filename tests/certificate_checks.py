"""Helpers shared by the paving-certificate tests: copying, hex coding, and the rejection check."""
from __future__ import annotations

import json

import numpy as np

from intervalcdpr.certificate import verify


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
