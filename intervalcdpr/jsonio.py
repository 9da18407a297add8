"""JSON for the engine's outputs: numpy arrays and scalars written as plain JSON values."""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["json_default"]


def json_default(o: Any) -> Any:
    """The ``default=`` hook of :func:`json.dumps` for numpy values.

    Arrays become (nested) lists and numpy scalars Python numbers; anything else
    raises ``TypeError``, as ``json.dumps`` does without a hook.

    >>> import json
    >>> json.dumps({"x": np.array([1.5, 2.0]), "n": np.int64(3)}, default=json_default)
    '{"x": [1.5, 2.0], "n": 3}'
    """
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"cannot serialize {type(o).__name__}")
