"""The book's sliding-mode controllers and their comparison controllers, as control laws in physical units.

``baselines.make("st-pid-ismc", params, dt)`` builds and resets a controller by its registry id; ``REGISTRY``
maps every id to its class. Every class declares its tuning ``SEARCH_SPACE`` beside its gains, and
``gains="tuned"`` loads the tuned set with its provenance (:mod:`baselines.gains`,
docs/controllers.md#tuning). Each module listed in ``_MODULES`` defines ``CONTROLLERS = {id: class}``.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Any

from baselines import gains
from baselines.base import Controller, ControllerBase
from quav_gym.params import QuadParams

#: Modules defining controllers (each exports CONTROLLERS: dict[str, type]).
_MODULES: tuple[str, ...] = (
    "ismc",
    "comparison",
    "backstepping",
    "global_smc",
    "terminal",
    "time_varying",
    "feedback_linearization",
    "fractional_smc",
    "fo_comparison",
)

REGISTRY: dict[str, type] = {}
for _mod in _MODULES:
    for _id, _cls in importlib.import_module(f"baselines.{_mod}").CONTROLLERS.items():
        if _id in REGISTRY:
            raise RuntimeError(f"controller id {_id!r} registered twice")
        REGISTRY[_id] = _cls


def names() -> list[str]:
    """Every registry id, sorted."""
    return sorted(REGISTRY)


def make(name: str, params: QuadParams | None = None, dt: float | None = None, **config: Any) -> Controller:
    """Build controller ``name`` with configuration ``config`` (gain set, flags, gain overrides).

    Args:
        name: Registry id (lowercase, e.g. ``"ranftsmc"``).
        params: Nominal parameters; with ``dt`` the controller is also reset.
        dt: Control period [s].
        **config: Passed to the controller's constructor (e.g. ``gains="realistic"``, ``sw="tanh"``).
            ``gains="tuned"`` applies the id's tuned gains file (:func:`baselines.gains.load_tuned`) on top of
            the gain set it was tuned from; the other keywords still apply.

    Returns:
        The controller (reset if params and dt were given). With ``gains="tuned"`` its ``config`` records
        ``gains="tuned"`` and the file in ``tuned_file``.

    Raises:
        ValueError: Unknown id; ``gains="tuned"`` without a valid tuned file for this id.
    """
    if not isinstance(name, str):
        raise TypeError(f"controller id must be a string (one of {', '.join(names())}), got {name!r}")
    if name not in REGISTRY:
        close = difflib.get_close_matches(name, list(REGISTRY), n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"unknown controller {name!r}.{hint} Known: {', '.join(names())}")
    tuned_file = None
    if config.get("gains") == "tuned":
        tuned = gains.load_tuned(name)
        # The caller's other keywords are kept and win over the tuned ones (an explicit override is deliberate).
        rest = {k: v for k, v in config.items() if k != "gains"}
        config = {**gains.gain_config(name, tuned.gains, base=tuned.base), **rest}
        tuned_file = tuned.path
    ctrl = REGISTRY[name](**config)
    if tuned_file is not None:
        ctrl.config = {**ctrl.config, "gains": "tuned", "tuned_file": tuned_file}  # type: ignore[attr-defined]
    if params is not None and dt is not None:
        ctrl.reset(params, dt)
    return ctrl


__all__ = ["REGISTRY", "Controller", "ControllerBase", "gains", "make", "names"]
