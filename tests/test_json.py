"""The JSON summaries (flutter results, reproduction summaries) are strict JSON."""

import json
from pathlib import Path

import numpy as np
from aeroharvest._json import jsonable


def test_jsonable_makes_strict_json_of_numpy_complex_and_non_finite_values():
    x = {
        1: np.float64(2.5),
        "a": np.array([[1, 2], [3, 4]], dtype=np.int32),
        "c": np.complex128(1 - 2j),
        "nan": [float("nan"), np.float32("inf"), complex(float("nan"), 1.0)],
        "flag": np.bool_(True),
        "path": Path("/tmp/x.nc"),
        "t": (np.int64(7), None, "s"),
    }
    text = json.dumps(jsonable(x), allow_nan=False)  # raises on any NaN or NumPy type left
    assert json.loads(text) == {
        "1": 2.5,
        "a": [[1, 2], [3, 4]],
        "c": [1.0, -2.0],
        "nan": [None, None, [None, 1.0]],
        "flag": True,
        "path": "/tmp/x.nc",
        "t": [7, None, "s"],
    }
