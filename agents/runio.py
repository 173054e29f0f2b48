"""Run files: CSV rows, episode logs (``.npz``), JSON/YAML-safe values, number formatting, versions.

Everything that reads or writes the files of an evaluation, sweep or training run folder without knowing
what produced them (no policies, no episodes), so every layer above can share one format:

* ``episodes.csv``-style CSV with exact floats (:func:`write_csv`, :func:`read_csv`, :func:`format_value`);
* one ``.npz`` log per episode under ``episodes/<policy>/`` (:func:`log_path`, :func:`save_log`,
  :func:`load_log`);
* plain data for JSON and YAML (:func:`json_default`, :func:`plain`), compact numbers (:func:`fmt`) and the
  library versions recorded in every config (:func:`versions`);
* whether a progress bar is wanted (:func:`progress_enabled`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import pathlib
import re
import sys
import zipfile
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def safe_name(name: str) -> str:
    """A file-name-safe version of a policy label."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "policy"


def format_value(v: Any) -> str:
    """CSV text of one value: floats with ``repr`` (exact round trip), bools as True/False."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def write_csv(path: str | pathlib.Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None
              ) -> pathlib.Path:
    """Write rows (dicts) as CSV with :func:`format_value`; columns default to the first row's keys."""
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([format_value(r.get(c, "")) for c in cols])
    return p


def read_csv(path: str | pathlib.Path) -> list[dict[str, str]]:
    """The rows of a CSV file as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def log_path(folder: str | pathlib.Path, policy: str, seed: int, labels: Mapping[str, Any] | None = None
             ) -> pathlib.Path:
    """Where the log of one episode lives: ``episodes/<policy>/[<labels>_]seed<seed>.npz``."""
    tag = "_".join(f"{k}-{safe_name(format_value(v))}" for k, v in (labels or {}).items())
    return pathlib.Path(folder) / "episodes" / safe_name(policy) / f"{tag + '_' if tag else ''}seed{seed}.npz"


#: Deflate level of the saved logs (1: fastest; any level gives the same arrays back).
LOG_COMPRESSLEVEL = 1


def save_log(path: str | pathlib.Path, log: Mapping[str, Any] | None, meta: Mapping[str, Any]) -> pathlib.Path:
    """Save an episode log (its arrays plus termination, truncated, steps, return, params) and ``meta`` (JSON).

    The file is what ``np.savez_compressed`` writes (a zip of ``.npy`` members, deflated), at deflate level
    :data:`LOG_COMPRESSLEVEL`.
    """
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {"meta_json": np.array(json.dumps(dict(meta), default=json_default))}
    if log is not None:
        payload.update({k: v for k, v in log.items() if isinstance(v, np.ndarray)})
        payload["termination"] = np.array(str(log["termination"]))
        payload["truncated"] = np.array(bool(log["truncated"]))
        payload["steps"] = np.array(int(log["steps"]))
        payload["return"] = np.array(float(log["return"]))
        payload["params_json"] = np.array(json.dumps(log.get("params", {}), default=json_default))
    with zipfile.ZipFile(p, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=LOG_COMPRESSLEVEL) as zf:
        for key, value in payload.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(value), allow_pickle=False)
    return p


def load_log(path: str | pathlib.Path) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """(log, meta) of a file written by :func:`save_log`; log is None for an episode that raised."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        if "t" not in z.files:
            return None, meta
        log: dict[str, Any] = {k: z[k] for k in z.files if k not in ("meta_json", "params_json", "termination",
                                                                       "truncated", "steps", "return")}
        log["termination"] = str(z["termination"])
        log["truncated"] = bool(z["truncated"])
        log["steps"] = int(z["steps"])
        log["return"] = float(z["return"])
        log["params"] = json.loads(str(z["params_json"]))
    return log, meta


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy values, tuples, sets and dataclasses (anything else as ``str``)."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, (tuple, set)):
        return list(o)
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return dataclasses.asdict(o)
    return str(o)


def fmt(v: Any, digits: int = 4) -> str:
    """A compact number: 4 significant digits, 'nan'/'inf' as such."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return f"{f:.{digits}g}"


def nan_last(v: float) -> float:
    """A sort key that puts NaN after every number."""
    return math.inf if math.isnan(v) else v


def versions() -> dict[str, str]:
    """Versions of numpy, gymnasium and Python (recorded in every run's config)."""
    import gymnasium

    return {"numpy": np.__version__, "gymnasium": gymnasium.__version__, "python": sys.version.split()[0]}


def plain(x: Any) -> Any:
    """Plain YAML data (tuples -> lists, numbers and strings kept)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if x is None or isinstance(x, bool):
        return x
    for t in (int, float, str):  # also their subclasses (numpy scalars, torch's TorchVersion string)
        if isinstance(x, t):
            return t(x)
    return str(x)


def progress_enabled(requested: bool = True) -> bool:
    """Whether to draw a progress bar: asked for, stderr is a terminal, and not in CI (``CI=true``).

    A bar written to a log file or a CI console is only noise (one line per refresh), so it is off there
    whatever the command line says.
    """
    if not requested or os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        return False
    return bool(getattr(sys.stderr, "isatty", lambda: False)())
