"""Gain sets as data: the tuning search spaces declared beside each controller's gains, and ``gains="tuned"``.

Every controller class declares ``SEARCH_SPACE: dict[str, GainRange]`` next to its gain sets
(docs/controllers.md#tuning). A name in a space addresses one scalar gain of the law, in the vocabulary of
the controller's own configuration:

* ``"k_pos"``: a constructor keyword (the gain overrides of the Ch. 4-7 cascade, ``K`` of GTVSMC, ``kp_pos``
  of FL), read from the controller's ``gains`` dict or its ``config``;
* ``"pos.kp"``: field ``kp`` of the loop's gains (``pos_gains`` / ``att_gains``: a dataclass, or the Ch. 3
  table overrides);
* a suffix ``[i]`` or ``[i,j]`` picks elements of a per-axis (or per-rate) tuple: ``"c1_pos[2]"`` is the z
  entry, ``"pos.c1[0,1]"`` sets x and y together. A name without a suffix on a tuple gain sets every element
  (the book's value must then be the same on every element).

Tuning changes these numbers only: switching kinds and boundary-layer widths, filters, clips, extraction
limits and presets stay those of the base gain set (``book`` or ``realistic``), so the law's structure never
changes. Tuned gains are stored as JSON with provenance, one file per controller id, in
:func:`tuned_dir` (``baselines/tuned/<id>.json``, shipped with the package; ``$QUAV_TUNED_DIR`` overrides
it). ``baselines.make(id, gains="tuned")`` loads it through :func:`tuned_config`.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, is_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

#: Environment variable that replaces the packaged tuned-gains directory (tests, private tuning runs).
TUNED_DIR_ENV = "QUAV_TUNED_DIR"
#: Keys a tuned file's provenance must carry (docs/controllers.md#tuning).
PROVENANCE_KEYS = ("study", "trials", "best_value", "seeds", "objective", "date", "command")

_NAME = re.compile(r"^(?:(?P<loop>[a-z]+)\.)?(?P<gain>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<idx>\d+(?:,\d+)*)\])?$")


@dataclass(frozen=True)
class GainRange:
    """Search range of one scalar gain: ``[low, high]``, sampled log-uniformly or uniformly.

    Attributes:
        low: Lower bound, in the gain's units (> 0 when ``log``).
        high: Upper bound (> low).
        log: Sample log-uniformly (gains whose scale is unknown within a decade or two); False for exponents
            and fractional orders, whose valid interval is bounded (e.g. 0 < alpha < 1).
    """

    low: float
    high: float
    log: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"GainRange needs finite low < high, got [{self.low}, {self.high}]")
        if self.log and self.low <= 0:
            raise ValueError(f"a log-uniform GainRange needs low > 0, got {self.low}")

    def __contains__(self, value: object) -> bool:
        return isinstance(value, (int, float)) and self.low <= float(value) <= self.high


def around(*values: float, factor: float = 10.0) -> GainRange:
    """Log-uniform range ``[min(values) / factor, max(values) * factor]``: a decade each side by default.

    Args:
        values: The gain's values in the book and realistic sets (all > 0).
        factor: How far the range reaches beyond them (> 1).
    """
    return GainRange(min(values) / factor, max(values) * factor, log=True)


def uniform(low: float, high: float) -> GainRange:
    """Uniform range (exponents and fractional orders, whose valid interval is what bounds them)."""
    return GainRange(low, high, log=False)


@dataclass(frozen=True)
class TunedGains:
    """A tuned gain set as loaded from its JSON file.

    Attributes:
        controller: Registry id.
        gains: Gain name -> value, exactly the names of the controller's ``SEARCH_SPACE``.
        base: Gain set the tuned values are applied on (``"book"`` or ``"realistic"``).
        provenance: Study, trials, best value, seeds, objective, date and command of the tuning run.
        path: File it was read from.
    """

    controller: str
    gains: dict[str, float]
    base: str
    provenance: dict[str, Any]
    path: str


def search_space(controller: str) -> dict[str, GainRange]:
    """The search space declared beside ``controller``'s gains (a copy)."""
    return dict(_cls(controller).SEARCH_SPACE)


def gain_values(ctrl: Any, names: Any = None) -> dict[str, float]:
    """The current values of named gains (default: the whole search space) of a built controller.

    Raises:
        ValueError: A name does not address a gain of ``ctrl``, or addresses tuple elements that differ.
    """
    names = list(type(ctrl).SEARCH_SPACE if names is None else names)
    return {name: _read(ctrl, name) for name in names}


def set_values(controller: str, gains: str = "book") -> dict[str, float]:
    """The values the search space's gains take in gain set ``gains`` (``"book"`` or ``"realistic"``)."""
    import baselines

    return gain_values(baselines.make(controller, gains=gains))


def gain_config(controller: str, gains: Mapping[str, float], base: str = "book") -> dict[str, Any]:
    """Constructor keywords that apply ``gains`` on top of gain set ``base`` (for ``baselines.make``).

    Args:
        controller: Registry id.
        gains: Gain name -> value, names from the controller's ``SEARCH_SPACE``.
        base: The gain set whose other gains and options are kept.

    Returns:
        ``{"gains": base, ...}``: keyword overrides and replaced loop gains.

    Raises:
        ValueError: An unknown gain name.
    """
    import baselines
    from baselines.ismc import ChannelGains

    space = _cls(controller).SEARCH_SPACE
    unknown = sorted(set(gains) - set(space))
    if unknown:
        raise ValueError(f"{controller}: {unknown} are not tunable gains; its search space has {sorted(space)}")
    ref = baselines.make(controller, gains=base)
    config: dict[str, Any] = {"gains": base}
    # Group the names by the attribute they write: the keyword (or loop field) and the elements they set.
    pending: dict[tuple[str | None, str], Any] = {}
    for name, value in gains.items():
        loop, gain, idx = _parse(name)
        key = (loop, gain)
        if key not in pending:
            pending[key] = _raw(ref, loop, gain)
        cur = pending[key]
        if isinstance(cur, (tuple, list, np.ndarray)):
            arr = np.array(cur, dtype=np.float64).reshape(-1)
            arr[list(range(arr.size)) if idx is None else idx] = float(value)
            pending[key] = arr
        else:
            if idx is not None and idx != [0]:
                raise ValueError(f"{controller}: {name!r} indexes the scalar gain {gain!r}")
            pending[key] = float(value)
    loops: dict[str, dict[str, Any]] = {}
    for (loop, gain), value in pending.items():
        v = tuple(float(x) for x in value) if isinstance(value, np.ndarray) else value
        if loop is None:
            config[gain] = v
        else:
            loops.setdefault(loop, {})[gain] = v
    for loop, fields in loops.items():
        obj = getattr(ref, f"{loop}_gains")
        if isinstance(obj, ChannelGains) or not is_dataclass(obj):
            # The Ch. 3 cascade takes table overrides (read like table entries) rather than a whole record.
            config[f"{loop}_gains"] = fields
        else:
            config[f"{loop}_gains"] = replace(obj, **fields)  # type: ignore[type-var]
    return config


def tuned_dir() -> Path:
    """Directory of the tuned gain files: ``$QUAV_TUNED_DIR`` if set, else ``baselines/tuned``."""
    env = os.environ.get(TUNED_DIR_ENV)
    return Path(env) if env else Path(__file__).with_name("tuned")


def tuned_path(controller: str, directory: str | os.PathLike[str] | None = None) -> Path:
    """Path of ``controller``'s tuned gain file (it may not exist)."""
    return Path(directory if directory is not None else tuned_dir()) / f"{controller}.json"


def load_tuned(controller: str, directory: str | os.PathLike[str] | None = None) -> TunedGains:
    """Read and check ``controller``'s tuned gains.

    Args:
        controller: Registry id.
        directory: Where the files are (default :func:`tuned_dir`).

    Raises:
        ValueError: No tuned file for this id, unreadable JSON, a missing or extra gain name (both named), a
            non-finite value, an unknown base set, or missing provenance keys.
    """
    space = _cls(controller).SEARCH_SPACE
    path = tuned_path(controller, directory)
    if not path.is_file():
        raise ValueError(f"{controller}: no tuned gains ({path} does not exist); tune it first "
                         f"(docs/controllers.md#tuning) or use gains='book' / 'realistic'")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{controller}: cannot read tuned gains {path}: {exc}") from exc
    if not isinstance(data, dict) or not isinstance(data.get("gains"), dict):
        raise ValueError(f"{controller}: {path} must hold a JSON object with a 'gains' object")
    gains = data["gains"]
    missing, extra = sorted(set(space) - set(gains)), sorted(set(gains) - set(space))
    if missing or extra:
        raise ValueError(f"{controller}: tuned gains {path} do not match the search space: "
                         f"missing {missing}, extra {extra}")
    bad = [k for k, v in gains.items() if isinstance(v, bool) or not isinstance(v, (int, float))
           or not math.isfinite(v)]
    if bad:
        raise ValueError(f"{controller}: tuned gains {path} have non-numeric or non-finite values for {sorted(bad)}")
    base = data.get("base", "book")
    if base not in ("book", "realistic"):
        raise ValueError(f"{controller}: tuned gains {path} have base {base!r}; expected 'book' or 'realistic'")
    prov = data.get("provenance")
    if not isinstance(prov, dict) or set(PROVENANCE_KEYS) - set(prov):
        have = sorted(prov) if isinstance(prov, dict) else []
        raise ValueError(f"{controller}: tuned gains {path} need provenance keys {list(PROVENANCE_KEYS)}, "
                         f"have {have}")
    return TunedGains(controller=controller, gains={k: float(v) for k, v in gains.items()}, base=base,
                      provenance=dict(prov), path=str(path))


def tuned_config(controller: str, config: Mapping[str, Any],
                 directory: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """``config`` with ``gains="tuned"`` replaced by the tuned gains' constructor keywords.

    The caller's other keywords are kept and win over the tuned ones (an explicit override is deliberate).
    """
    tuned = load_tuned(controller, directory)
    rest = {k: v for k, v in config.items() if k != "gains"}
    return {**gain_config(controller, tuned.gains, base=tuned.base), **rest}  # same merge as baselines.make


# ------------------------------------------------------------------------------------------ internals


def _cls(controller: str) -> Any:
    # The registry is read at call time: baselines/__init__ imports every controller module, and those import
    # this one for GainRange while the package is still initialising.
    import baselines

    baselines.make(controller)  # the registry's unknown-id error (with suggestions)
    cls = baselines.REGISTRY[controller]
    if not hasattr(cls, "SEARCH_SPACE"):
        raise ValueError(f"{controller}: no search space declared beside its gains")
    return cls


def _parse(name: str) -> tuple[str | None, str, list[int] | None]:
    m = _NAME.match(name)
    if m is None:
        raise ValueError(f"{name!r} is not a gain name ('gain', 'loop.gain', optionally with [i] or [i,j])")
    idx = [int(i) for i in m["idx"].split(",")] if m["idx"] else None
    return m["loop"], m["gain"], idx


def _raw(ctrl: Any, loop: str | None, gain: str) -> Any:
    """The value (scalar or tuple) a gain name's attribute holds in a built controller."""
    who = getattr(ctrl, "name", type(ctrl).__name__)
    if loop is None:
        g = getattr(ctrl, "gains", None)
        if isinstance(g, dict) and gain in g:
            return g[gain]
        if gain in ctrl.config:
            return ctrl.config[gain]
        raise ValueError(f"{who}: {gain!r} is neither a gain nor a keyword of this controller")
    obj = getattr(ctrl, f"{loop}_gains", None)
    if obj is None:
        raise ValueError(f"{who}: no loop {loop!r} (attribute {loop}_gains)")
    if isinstance(obj, Mapping):
        if gain in obj:
            return obj[gain]
    elif hasattr(obj, gain):
        return getattr(obj, gain)
    raise ValueError(f"{who}: {loop}_gains has no gain {gain!r}")


def _read(ctrl: Any, name: str) -> float:
    loop, gain, idx = _parse(name)
    value = _raw(ctrl, loop, gain)
    if isinstance(value, bool) or value is None:
        raise ValueError(f"{ctrl.name}: {name!r} is not a numeric gain ({value!r})")
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    sel = arr if idx is None else arr[idx]
    if np.ptp(sel) > 0:
        raise ValueError(f"{ctrl.name}: {name!r} covers elements with different values {sel.tolist()}; "
                         f"index them separately")
    return float(sel[0])


__all__ = ["PROVENANCE_KEYS", "TUNED_DIR_ENV", "GainRange", "TunedGains", "around", "gain_config", "gain_values",
           "load_tuned", "search_space", "set_values", "tuned_config", "tuned_dir", "tuned_path", "uniform"]
