"""Validation of user input at the boundary: every check names the argument and what it accepts.

Numbers are accepted as any real scalar (Python int/float or a numpy scalar such as ``np.float32(3.0)``), never
as bool or str; a bad value raises ValueError (TypeError for a wrong container type) before anything reaches
numpy or the compiled engine, so a mistake never turns into a NaN or a silent coercion deep inside.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any


def is_real(value: Any) -> bool:
    """True for a real scalar that is not a bool (Python or numpy)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def real(name: str, value: Any, *, low: float | None = None, strict: bool = False, finite: bool = True) -> float:
    """``value`` as a float, or ValueError naming ``name`` (not a number, not finite, or below ``low``)."""
    if not is_real(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if finite and not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (v <= low if strict else v < low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low:g}, got {value!r}")
    return v


def flag(name: str, value: Any) -> bool:
    """``value`` if it is a bool (Python or numpy), else ValueError naming ``name``."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return bool(value)
    raise ValueError(f"{name} must be True or False, got {value!r}")


def speed_or_range(name: str, value: Any) -> float | tuple[float, float]:
    """A speed >= 0 [m/s] or a (low, high) range with 0 <= low <= high, as floats."""
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a speed >= 0 m/s or a (low, high) range, got {value!r}")
        lo, hi = (real(f"{name}[{i}]", v, low=0.0) for i, v in enumerate(value))
        if lo > hi:
            raise ValueError(f"{name} range must have low <= high, got {value!r}")
        return (lo, hi)
    return real(name, value, low=0.0)


def choice(name: str, value: Any, known: Iterable[str]) -> str:
    """``value`` if it is one of ``known``, else ValueError with the closest names suggested."""
    options = list(known)
    if isinstance(value, str) and value in options:
        return value
    close = difflib.get_close_matches(str(value), options, n=3) if isinstance(value, str) else []
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"{name}: unknown value {value!r}.{hint} Known: {', '.join(options)}")


def factors(name: str, value: Any, known: Iterable[str]) -> dict[str, float]:
    """A mapping of field name -> finite multiplicative factor > 0; unknown names get a suggestion."""
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a dict of field name -> factor, got {type(value).__name__}")
    fields = list(known)
    out: dict[str, float] = {}
    for key, f in value.items():
        choice(f"{name} field", key, fields)
        out[key] = real(f"{name}[{key!r}]", f, low=0.0, strict=True)
    return out
