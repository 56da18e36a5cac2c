"""The JSON form of recorded figures (``benchmarks/results``): compact, floats at 9 significant digits."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def float32_digits(value: Any) -> Any:
    """``value`` (parsed JSON) with each float at 9 significant digits: every float32 exactly."""
    if isinstance(value, float):
        return float(f"{value:.9g}")
    if isinstance(value, list | tuple):
        return [float32_digits(v) for v in value]
    if isinstance(value, dict):
        return {k: float32_digits(v) for k, v in value.items()}
    return value


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` to ``path`` as a record keeps it: no indentation, floats at 9 significant
    digits (a benchmark's JSON rewritten indented had doubled some records' size on disk)."""
    Path(path).write_text(json.dumps(float32_digits(data), separators=(",", ":")) + "\n")
