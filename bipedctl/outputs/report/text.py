"""Markdown pieces every report section shares: numbers, percentages, table cells."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def fmt(value: float | None, digits: int = 3) -> str:
    """A number to ``digits`` significant digits; "—" for None."""
    if value is None:
        return "—"
    return f"{value:.{digits}g}"


def percent(value: float) -> str:
    """A percentage [%] to two significant digits: 0.31 %, 4.2 %, 54 %."""
    return "0 %" if value == 0 else f"{value:.2g} %" if value < 10 else f"{value:.0f} %"


def cell(text: str) -> str:
    """Text safe inside a Markdown table cell (|x| would end the cell)."""
    return text.replace("|", "\\|")


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table's lines."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]


def event_details(details: dict[str, Any]) -> str:
    """An event's fields as one line (floats to 4 digits, vectors rounded)."""
    parts = []
    for key, value in details.items():
        if isinstance(value, float):
            parts.append(f"{key} {value:.4g}")
        elif isinstance(value, dict):
            inner = ", ".join(f"{k} {np.round(v, 4).tolist()}" for k, v in value.items())
            parts.append(f"{key}: {inner}")
        elif isinstance(value, list):
            parts.append(f"{key} {np.round(value, 4).tolist()}")
        else:
            parts.append(f"{key} {value}")
    return "; ".join(parts)
