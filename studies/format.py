"""Text for people: numbers without float residue and docstrings without reST markup."""
from __future__ import annotations

import math
import re

_ROLE = re.compile(r":[a-z]+:`~?([^`<]+?)(?:\s*<[^>]+>)?`")
_LITERAL = re.compile(r"``([^`]+)``")
_INTERPRETED = re.compile(r"`([^`]+)`")


def number(value, digits: int = 4) -> str:
    """``value`` for a table: ``digits`` significant digits, 0 for residues below 1e-12, '–' for none/NaN."""
    if value is None:
        return "–"
    if isinstance(value, bool) or isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return value
    value = float(value)
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    if abs(value) < 1e-12:
        return "0"
    if 10 ** digits <= abs(value) < 1e12:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


def plain(text: str) -> str:
    """Docstring text as plain text: ``:mod:`~a.b.c``` -> ``c``, double and single back-quotes removed."""
    text = _ROLE.sub(lambda m: m.group(1).split(".")[-1] if m.group(0).startswith(":") and "~" in m.group(0)
                     else m.group(1), str(text))
    text = _LITERAL.sub(r"\1", text)
    return _INTERPRETED.sub(r"\1", text)
