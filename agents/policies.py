"""What acts in ``QuavWind-v0``: book controllers as policies, saved SB3 models, and their plain-data specs.

* :class:`ControllerPolicy`: any registry controller acting through the observation alone, behind SB3's
  ``predict`` (batched).
* :func:`load_sb3` / :class:`SB3Policy`: a saved SB3 model with its VecNormalize statistics (SB3 imported only
  when a model is loaded).
* :class:`PolicySpec`: what to evaluate, as plain data that can be sent to another process, and
  :func:`build_policy`, the object that flies it.
"""

from __future__ import annotations

import copy
import json
import pathlib
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import baselines
from baselines import gains as gainsets
from baselines.base import Controller, internal_states
from quav_gym import interface
from quav_gym.motors import allocate_many, ideal_rotor_speeds_batch
from quav_gym.params import QuadParams


class ControllerPolicy:
    """SB3's ``PolicyPredictor`` protocol around a book controller, so it is scored like a learned model.

    The controller sees only what the observation carries (``interface.decode_obs``) and the **nominal**
    parameters of the env's scenario and preset, never the randomised plant (docs/controllers.md#controller-interface,
    docs/model.md#action). One controller instance runs the whole batch of observations (a VecEnv's n envs, or one env)
    with batch size n; it is reset again with the new n whenever the batch size changes. Each row has its own clock, the
    number of control steps since that env's episode started times ``ctrl_dt``; ``episode_start[i]`` restarts row i
    (``reset_rows``) and its clock.

    Args:
        controller: A registry id (e.g. ``"st-pid-ismc"``) or a Controller instance (copied, then reset).
        env: The environment (any wrapper of a QuavWindEnv, or a VecEnv whose first env is one); only its
            nominal parameters, ``ctrl_dt``, preset and action mode are read.
        **config: Constructor options when ``controller`` is an id, on top of the scenario's
            ``controller_config`` for that id. Without ``gains`` (here or in the scenario's options) the gain
            set is :func:`default_gains`: the book's on the book preset, ``"tuned"`` on the realistic preset
            when the id has a tuned file (docs/controllers.md#tuning), else ``"realistic"``
            (docs/controllers.md#common-7). ``gains="book"``, ``"realistic"`` or ``"tuned"`` picks one.

    Attributes:
        gains: The gain set the controller was built with (``"book"``, ``"realistic"`` or ``"tuned"``), as its
            ``config`` records it; evaluations write it beside every episode.
        gains_fallback: Why the default fell back to ``"realistic"`` (the tuned file that is missing), or ""
            when no fallback happened.
        diagnostics: Per-row view of the controller's last diagnostics: ``diagnostics[i]`` is a dict of env
            i's values (``len`` is the batch size).
    """

    def __init__(self, controller: str | Controller, env: Any, **config: Any) -> None:
        base = _unwrap(env)
        self.nominal: QuadParams = base.nominal
        self.ctrl_dt = float(base.dt)
        self.action_mode = base.action_mode
        self.gains_fallback = ""
        if isinstance(controller, str):
            # The scenario's per-controller options (the book's gain set for that chapter), then the caller's.
            config = {**base.controller_config.get(controller, {}), **config}
            if "gains" not in config and not self.nominal.ideal_actuators:
                # On the book preset nothing is added: the constructor's default is the book's set.
                config["gains"], self.gains_fallback = _default_gains(controller, False)
            self._proto: Controller = baselines.make(controller, **config)
            self.name = controller
        else:
            if not isinstance(controller, Controller):
                raise TypeError(f"controller must be a registry id (one of {', '.join(baselines.names())}) or a "
                                f"Controller instance, got {controller!r}")
            if config:
                raise TypeError("config keywords are only accepted with a controller id")
            self._proto = controller
            self.name = getattr(controller, "name", type(controller).__name__)
        # What was built, not what was asked: the Ch. 3 cascade leaves the book's set out of its config.
        self.gains: str = str((getattr(self._proto, "config", None) or {}).get("gains") or "book")
        self._ctrl: Controller | None = None
        self.n = 0
        self._steps = np.zeros(0, dtype=np.int64)

    # Batch management ------------------------------------------------------------------------------------
    def _ensure(self, n: int) -> Controller:
        """The controller, (re)built and reset with batch size ``n`` if it does not have it yet."""
        if self._ctrl is None or self.n != n:
            ctrl = copy.deepcopy(self._proto)
            ctrl.reset(self.nominal, self.ctrl_dt, n)
            self._ctrl, self.n = ctrl, n
            self._steps = np.zeros(n, dtype=np.int64)
        return self._ctrl

    def shadow(self) -> ControllerPolicy:
        """A copy to call ``predict`` on without advancing this policy (the residual's zero-residual preview).

        It is ``copy.deepcopy(self)`` except that what no call changes in place is shared: the prototype, the
        nominal parameters and the controller's :meth:`~baselines.base.ControllerBase.read_only_parts`. Its calls
        give the same results as the deep copy's, bit for bit (tested for every controller).
        """
        memo: dict[int, Any] = {id(self._proto): self._proto, id(self.nominal): self.nominal}
        parts = getattr(self._ctrl, "read_only_parts", None)
        if parts is not None:
            memo.update(parts())
        return copy.deepcopy(self, memo)

    def reset(self, index: int | None = None) -> None:
        """Restart one env's row (or every row) of the controller and its clock."""
        ctrl = self._ensure(max(self.n, 1))
        mask = np.ones(self.n, dtype=bool) if index is None else _mask(self.n, [index])
        ctrl.reset_rows(mask)
        self._steps[mask] = 0

    @property
    def batch_controller(self) -> Controller:
        """The one controller instance running every row (built with batch 1 if no batch was seen yet)."""
        return self._ensure(max(self.n, 1))

    @property
    def controller(self) -> _RowView:
        """Env 0's view of the controller: ``internal_state()`` (k,), ``diagnostics`` of row 0, the rest delegated."""
        return _RowView(self.batch_controller, 0)

    def internal_state(self) -> npt.NDArray[np.float64]:
        """The controller's memory, (n, k)."""
        return internal_states(self.batch_controller)

    @property
    def diagnostics(self) -> _RowDiagnostics:
        """Per-row diagnostics of the last call (``diagnostics[i]`` is a dict)."""
        d = getattr(self._ctrl, "diagnostics", None) or {}
        return _RowDiagnostics(d, self.n)

    # Acting ----------------------------------------------------------------------------------------------
    def _act(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Normalised actions (n, 4) for a batch of observations (n, obs_dim); advances every row's clock."""
        ctrl = self._ensure(batch.shape[0])
        o = interface.decode_obs(batch)
        t = np.asarray(self._steps * self.ctrl_dt, dtype=np.float64)
        u = ctrl(t, o.state, o.ref)
        if type(u) is not np.ndarray or u.dtype != np.float64 or u.shape != (self.n, 4):
            u = np.asarray(u, dtype=np.float64).reshape(self.n, 4)
        self._steps += 1
        if self.action_mode == "wrench":
            a = interface.wrench_to_action(u, self.nominal)
        elif self.nominal.ideal_actuators:
            om = np.empty_like(u)
            ideal_rotor_speeds_batch(np.ascontiguousarray(u), self.nominal.to_array(), om)
            a = interface.rotor_speeds_to_action(om, self.nominal)
        else:
            a = interface.rotor_speeds_to_action(allocate_many(u, self.nominal)[0], self.nominal)
        # minimum(maximum(.)) is np.clip's elementwise rule (NaN kept), without its Python wrappers.
        return np.minimum(np.maximum(a, -1.0), 1.0).astype(np.float32)

    def act(self, obs: npt.ArrayLike, index: int = 0) -> npt.NDArray[np.float32]:
        """Normalised action (4,) for the one observation of a single env (batch 1); advances its clock.

        Kept for :mod:`agents.residual`, which flies one env; ``index`` must be 0.
        """
        if index != 0:
            raise ValueError("act() drives a single env (index 0); use predict() for a batch")
        return self._act(np.asarray(obs, dtype=np.float32).reshape(1, -1))[0]

    def predict(self, observation: npt.ArrayLike, state: tuple[np.ndarray, ...] | None = None,
                episode_start: npt.ArrayLike | None = None, deterministic: bool = True
                ) -> tuple[npt.NDArray[np.float32], tuple[np.ndarray, ...] | None]:
        """SB3 ``predict``: actions for one observation (obs_dim,) or a batch (n_envs, obs_dim).

        ``episode_start[i]`` True restarts row i before it acts (SB3's evaluate_policy passes it).
        """
        obs = observation if type(observation) is np.ndarray and observation.dtype == np.float32 \
            else np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        ctrl = self._ensure(batch.shape[0])
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool)
            if starts.shape != (self.n,):
                starts = np.broadcast_to(np.atleast_1d(starts), (self.n,))
            if starts.any():
                ctrl.reset_rows(starts.copy())
                self._steps[starts] = 0
        actions = self._act(batch)
        return (actions[0] if single else actions), state


#: Gain sets a controller can be built with (docs/controllers.md#tuning); ``id@set`` policy strings name one.
GAIN_SETS = ("book", "realistic", "tuned")


def default_gains(controller: str, env: Any) -> str:
    """The gain set :class:`ControllerPolicy` gives registry id ``controller`` in ``env`` when none is asked for.

    The book's gains on the book preset (ideal actuators: the book's own plant); on the realistic preset the
    tuned gains when ``baselines/tuned/<id>.json`` (or ``$QUAV_TUNED_DIR``) has them, else ``"realistic"``.
    A scenario's ``controller_config`` that names a set wins over this (the policy reads it first).

    Args:
        controller: Registry id.
        env: Any env :class:`ControllerPolicy` accepts.
    """
    return _default_gains(controller, _unwrap(env).nominal.ideal_actuators)[0]


def _default_gains(controller: str, ideal_actuators: bool) -> tuple[str, str]:
    """(gain set, reason of a fallback or "") of :func:`default_gains`."""
    if ideal_actuators:
        return "book", ""
    path = gainsets.tuned_path(controller)
    # Only a missing file falls back: a file that exists but does not load is an error baselines.make reports.
    if path.is_file():
        return "tuned", ""
    return "realistic", f"no tuned gains for {controller} ({path} does not exist)"


def policy_gains(policy: Any) -> str:
    """The gain set of a built policy: a ControllerPolicy's, a residual's prior's, or "" for a learned model."""
    if isinstance(policy, ControllerPolicy):
        return policy.gains
    prior = getattr(getattr(policy, "_prior", None), "policy", None)  # ResidualPolicy -> _Prior -> ControllerPolicy
    return prior.gains if isinstance(prior, ControllerPolicy) else ""


class _RowDiagnostics(Sequence[dict[str, Any]]):
    """Read-only per-row view of a batched diagnostics dict (values with leading axis n)."""

    def __init__(self, diag: dict[str, Any], n: int) -> None:
        self._diag, self._n = diag, n

    def __len__(self) -> int:
        return self._n

    @property
    def batched(self) -> dict[str, Any]:
        """The batched dict itself (values with leading axis n), for readers that take every row at once."""
        return self._diag

    def __getitem__(self, i: int) -> dict[str, Any]:  # type: ignore[override]
        if not -self._n <= i < self._n:
            raise IndexError(i)
        return {k: _row(v, i) for k, v in self._diag.items()}

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return (self[i] for i in range(self._n))


class _RowView:
    """One row of a batched controller seen as a single-vehicle controller's memory and diagnostics."""

    def __init__(self, ctrl: Controller, row: int) -> None:
        self._ctrl, self._row = ctrl, row

    def internal_state(self) -> npt.NDArray[np.float64]:
        """This row's memory (k,)."""
        return internal_states(self._ctrl)[self._row]

    @property
    def diagnostics(self) -> dict[str, Any]:
        """This row's diagnostics of the last call."""
        d = getattr(self._ctrl, "diagnostics", None) or {}
        return {k: _row(v, self._row) for k, v in d.items()}

    def __getattr__(self, name: str) -> Any:
        if name in ("_ctrl", "_row"):  # not yet set (copy / unpickling)
            raise AttributeError(name)
        return getattr(self._ctrl, name)

    def __repr__(self) -> str:
        return f"row {self._row} of {self._ctrl!r}"


def _row(v: Any, i: int) -> Any:
    a = v if type(v) is np.ndarray else np.asarray(v)
    if a.ndim == 0:
        return v
    r = a[i]
    return r.item() if r.ndim == 0 else r


def _mask(n: int, rows: list[int]) -> npt.NDArray[np.bool_]:
    m = np.zeros(n, dtype=bool)
    m[rows] = True
    return m


def _unwrap(env: Any) -> Any:
    if hasattr(env, "envs"):  # SB3 VecEnv (DummyVecEnv)
        env = env.envs[0]
    base = env.unwrapped if isinstance(env, gym.Env) else env
    if not hasattr(base, "nominal"):
        raise TypeError(f"ControllerPolicy needs a QuavWind environment, got {type(base).__name__}")
    return base


# ------------------------------------------------------------------------------------ saved SB3 models

#: SB3 algorithms that ``algo:path`` policy strings may name (lowercase -> class name).
SB3_ALGOS = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "a2c": "A2C", "ddpg": "DDPG", "dqn": "DQN", "tqc": "TQC",
             "crossq": "CrossQ", "ars": "ARS"}
#: Those of :data:`SB3_ALGOS` that sb3-contrib provides (ARS: trained by agents.ars on the batched engine).
SB3_CONTRIB_ALGOS = ("tqc", "crossq", "ars")
#: VecNormalize statistics looked for beside a saved model when none is given.
VECNORMALIZE_NAMES = ("vecnormalize.pkl", "vec_normalize.pkl")


def check_model_file(path: str | pathlib.Path) -> pathlib.Path:
    """``path`` as a Path if it is a saved SB3 model (a zip archive with a ``data`` member), else raise.

    Cheap (no SB3 import), so callers check every model before the first episode flies.

    Raises:
        FileNotFoundError: Nothing at ``path`` (``no model at <path>``).
        ValueError: A file that is not a saved SB3 model.
    """
    p = pathlib.Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no model at {p}")
    try:
        with zipfile.ZipFile(p) as zf:
            zf.getinfo("data")
    except (zipfile.BadZipFile, KeyError):
        raise ValueError(f"{p} is not a saved SB3 model (expected the .zip that model.save() writes)") from None
    return p


def infer_sb3_algo(path: str | pathlib.Path) -> str:
    """The algorithm of a saved SB3 model, read from its zip's ``data`` (policy class module and fields).

    SAC, TD3 (also DDPG, a TD3 subclass) and DQN have their own policy modules; PPO and A2C share the
    actor-critic policy and are told apart by PPO's ``clip_range``.
    """
    with zipfile.ZipFile(check_model_file(path)) as zf:
        try:
            data = json.loads(zf.read("data").decode())
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ValueError(f"{path} is not a saved SB3 model (its 'data' member is not JSON)") from None
    policy_class = data.get("policy_class", {})
    module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    if module == "agents.ars_policy":  # the policy of agents.ars (an sb3-contrib ARS model)
        return "ars"
    for algo in ("sac", "td3", "dqn", "ppo", "a2c", "tqc", "crossq", "ars"):
        if f".{algo}." in f".{module}.":
            return algo
    if module.endswith("common.policies"):
        return "ppo" if "clip_range" in data else "a2c"
    raise ValueError(f"cannot tell the algorithm of {path} (policy module {module!r}); write it as 'sac:{path}'")


class SB3Policy:
    """A loaded SB3 model with its (optional) VecNormalize observation statistics, behind ``predict``."""

    def __init__(self, model: Any, obs_normalizer: Any = None, name: str = "") -> None:
        self.model = model
        self.obs_normalizer = obs_normalizer
        self.name = name

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3 ``predict``, on normalised observations when statistics were loaded."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_normalizer is not None:
            obs = np.asarray(self.obs_normalizer.normalize_obs(obs), dtype=np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


#: Models loaded in this process (path, algo, stats) -> SB3Policy; predict is stateless for MLP policies.
_MODEL_CACHE: dict[tuple[str, int, int, str, str | None], SB3Policy] = {}


def load_sb3(path: str | pathlib.Path, algo: str | None = None, vecnormalize: str | None = None,
             name: str = "") -> SB3Policy:
    """Load a saved SB3 model (importing stable_baselines3 only now) and its VecNormalize statistics.

    Args:
        path: The model's ``.zip``.
        algo: ``"ppo"``, ``"sac"``, ``"td3"``...; None reads it from the file.
        vecnormalize: Path of pickled VecNormalize statistics; None looks for ``vecnormalize.pkl`` (or
            ``vec_normalize.pkl``) beside the model and uses none if absent.
        name: Label of the policy.
    """
    import pickle

    p = check_model_file(path)
    algo = (algo or infer_sb3_algo(p)).lower()
    if algo not in SB3_ALGOS:
        raise ValueError(f"unknown SB3 algorithm {algo!r}; known: {sorted(SB3_ALGOS)}")
    if vecnormalize is None:
        found = [p.parent / n for n in VECNORMALIZE_NAMES if (p.parent / n).exists()]
        vecnormalize = str(found[0]) if found else None
    # The file's identity is part of the key, so a model re-saved at the same path is loaded again, not served stale.
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size, algo, vecnormalize)
    if key not in _MODEL_CACHE:
        if algo in SB3_CONTRIB_ALGOS:
            import sb3_contrib

            cls = getattr(sb3_contrib, SB3_ALGOS[algo])
        else:
            import stable_baselines3

            cls = getattr(stable_baselines3, SB3_ALGOS[algo])
        model = cls.load(str(p), device="cpu")
        normalizer = None
        if vecnormalize is not None:
            with open(vecnormalize, "rb") as fh:
                normalizer = pickle.load(fh)  # a VecNormalize without its venv: normalize_obs still works
            normalizer.training = False
        _MODEL_CACHE[key] = SB3Policy(model, normalizer, name)
    return _MODEL_CACHE[key]


# ------------------------------------------------------------------------------- what to evaluate


#: The kinds of :class:`PolicySpec`.
POLICY_KINDS = ("controller", "sb3", "object")


@dataclass(frozen=True)
class PolicySpec:
    """What to evaluate, as plain data so it can be sent to another process.

    Attributes:
        name: Label in every table and file name (unique within an evaluation).
        kind: ``"controller"`` (registry id), ``"sb3"`` (path of a saved model) or ``"object"`` (``target``
            has ``predict``; deep-copied per batch of episodes, so it must be picklable for ``jobs > 1``; it
            should accept a batch of observations (n, obs_dim) with ``episode_start`` (n,) and keep its rows
            independent, as SB3 policies do; one that only takes a single observation is flown one episode
            at a time).
        target: Registry id, model path, or the object.
        algo: SB3 algorithm (``"ppo"``, ``"sac"``, ``"td3"``...) of a saved model; None: read from the file.
        config: Constructor options of a controller (e.g. ``{"gains": "book"}``).
        vecnormalize: Path of the VecNormalize statistics of a saved model; None: looked for beside it.
    """

    name: str
    kind: str
    target: Any
    algo: str | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    vecnormalize: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a policy name must be a non-empty string, got {self.name!r}")
        if self.kind not in POLICY_KINDS:
            raise ValueError(f"unknown policy kind {self.kind!r}; known: {', '.join(POLICY_KINDS)}")
        if self.kind == "object" and not hasattr(self.target, "predict"):
            raise TypeError(f"policy {self.name!r}: an 'object' target needs predict(), got {self.target!r}")
        if self.kind in ("controller", "sb3") and not isinstance(self.target, (str, pathlib.Path)):
            raise TypeError(f"policy {self.name!r}: a {self.kind!r} target is a registry id or a path, "
                            f"got {self.target!r}")
        if self.algo is not None and self.algo not in SB3_ALGOS:
            raise ValueError(f"policy {self.name!r}: unknown SB3 algorithm {self.algo!r}; known: "
                             f"{', '.join(sorted(SB3_ALGOS))}")
        if not isinstance(self.config, Mapping):
            raise TypeError(f"policy {self.name!r}: config must be a mapping, got {self.config!r}")

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (objects by type name)."""
        target = self.target if self.kind != "object" else type(self.target).__name__
        return {"name": self.name, "kind": self.kind, "target": str(target), "algo": self.algo,
                "config": dict(self.config), "vecnormalize": self.vecnormalize}


def build_policy(spec: PolicySpec, env: Any) -> Any:
    """The object whose ``predict`` flies a batch of episodes of ``spec`` in ``env`` (fresh for controllers)."""
    if spec.kind == "controller":
        return ControllerPolicy(spec.target, env, **dict(spec.config))
    if spec.kind == "sb3":
        return load_sb3(spec.target, spec.algo, spec.vecnormalize, spec.name)
    if spec.kind == "object":
        # A copy per batch, so an object with internal state flies every batch from the same start and a run in
        # processes (which pickles it) equals the in-process run.
        return copy.deepcopy(spec.target)
    raise ValueError(f"unknown policy kind {spec.kind!r}")
