"""PPO / SAC / TD3 (SB3) and TQC / CrossQ (sb3-contrib) from plain YAML hyperparameters in rl-zoo3's format.

``agents/hyperparams/<algo>.yaml`` maps an env id to the algorithm's keywords, using only keys rl-zoo3
understands, so the same file trains with ``python -m rl_zoo3.train --algo <algo> --env QuavWind-v0
--gym-packages quav_gym agents --conf-file agents/hyperparams/<algo>.yaml`` and with ``quav train``::

    QuavWind-v0:
      n_timesteps: 100000          # default budget of `quav train` (not an SB3 keyword)
      n_envs: 1                    # sub-envs of the batched vector env (not an SB3 keyword)
      normalize: {norm_obs: true, norm_reward: false}   # VecNormalize options, or true / false
      policy: MlpPolicy
      callback: agents.callbacks.ZeroActionInit   # zero the policy's action layer: initial (mean) action 0
      learning_rate: 3.0e-4        # a float, or "lin_3.0e-4" for a linear decay to 0
      noise_type: normal           # TD3 exploration noise (with noise_std), as rl-zoo3 spells it
      noise_std: 0.1
      policy_kwargs: {net_arch: [256, 256]}      # a mapping (rl-zoo3 passes it on as is)
      ...                          # any other keyword of the SB3 class, as plain data
    QuavWindResidual-v0:           # read by rl-zoo3 only (`quav train --prior` reads the QuavWind-v0 entry)
      <<: *quavwind                # a YAML merge of the entry above
      env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}

The file is read with ``yaml.safe_load`` (no Python tags) and nothing in it is evaluated. ``policy_kwargs`` is a
mapping with keys limited to :data:`POLICY_KWARGS`; the YAML files leave ``activation_fn`` at SB3's default (tanh
for PPO, relu for SAC and TD3) because rl-zoo3 would pass a name through unmapped, but an override may still
name one of :data:`ACTIVATIONS`. ``callback`` may only name :data:`ZERO_ACTION_INIT` here
(:func:`zero_action_init`). Action noise is rl-zoo3's ``noise_type: normal | ornstein-uhlenbeck`` with
``noise_std``, or the older ``action_noise: {type: ..., sigma: ...}``; ``train_freq`` may be a list
``[1, episode]``; ``env_kwargs`` is rl-zoo3's and is refused by :func:`agents.train.train` (give them as
``TrainArgs.env_kwargs``); every other key must be a keyword of the algorithm's constructor (a typo raises with
a suggestion). torch and SB3 are imported only when a model is built. TQC and CrossQ come from sb3-contrib
(:func:`algo_class`); CrossQ has no target networks (no ``tau``) and BatchRenorm in its networks, left at
sb3-contrib's defaults. ``make_model(..., asymmetric=True)`` swaps the YAML's ``policy`` for the
asymmetric actor-critic policy of :mod:`agents.asymmetric` (docs/tasks.md#what-the-agent-sees).

Defaults are small and chosen for a 2-core CPU machine with one torch thread (see the YAML comments).
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
import pathlib
from collections.abc import Callable, Mapping
from typing import Any

from agents.envs import normalize_options

#: Algorithms this factory builds (lowercase name -> SB3 class name).
ALGOS: dict[str, str] = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "tqc": "TQC", "crossq": "CrossQ"}
#: Algorithms of sb3-contrib rather than stable_baselines3 (the ``[train]`` extra installs both).
CONTRIB_ALGOS = ("tqc", "crossq")
#: Folder of the YAML files ``<algo>.yaml``.
HYPERPARAMS_DIR = pathlib.Path(__file__).resolve().parent / "hyperparams"
#: Activation names a YAML file may use (name -> attribute of ``torch.nn``).
ACTIVATIONS: dict[str, str] = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU",
                               "gelu": "GELU", "silu": "SiLU"}
#: ``policy_kwargs`` entries a YAML file may set (all plain data once activation_fn is mapped).
POLICY_KWARGS = {"net_arch", "activation_fn", "log_std_init", "ortho_init", "squash_output", "use_expln",
                 "full_std", "n_critics", "share_features_extractor", "normalize_images", "clip_mean",
                 "n_quantiles"}
#: Keys of a YAML entry that configure the run rather than the SB3 constructor (rl-zoo3 reads them the same way).
RUN_KEYS = {"n_timesteps", "n_envs", "normalize", "callback", "env_kwargs", "noise_type", "noise_std"}
#: The one ``callback`` the project's training understands (the dotted path rl-zoo3 imports).
ZERO_ACTION_INIT = "agents.callbacks.ZeroActionInit"
#: rl-zoo3 noise types (``noise_type``), also the ``type`` of the older ``action_noise`` mapping.
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def hyperparams_path(algo: str) -> pathlib.Path:
    """The YAML file of ``algo``."""
    return HYPERPARAMS_DIR / f"{check_algo(algo)}.yaml"


def check_algo(algo: str) -> str:
    """``algo`` lowercased if it is one of :data:`ALGOS`, else ValueError with a suggestion."""
    name = str(algo).lower()
    if name not in ALGOS:
        close = difflib.get_close_matches(name, list(ALGOS), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        if name == "ars":  # sb3-contrib's ARS evaluates one candidate at a time; ours flies them all at once
            hint = " ARS trains on the batched engine with python train.py ars (docs/tasks.md#random-search-ars)."
        raise ValueError(f"unknown algorithm {algo!r}.{hint} Known: {sorted(ALGOS)}")
    return name


def read_hyperparams(algo: str, env_id: str = "QuavWind-v0", path: str | pathlib.Path | None = None,
                     overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id``: the YAML entry, then ``overrides`` on top, validated.

    Args:
        algo: A key of :data:`ALGOS` (``"ppo"``, ``"sac"``, ``"td3"``, ``"tqc"``, ``"crossq"``).
        env_id: Top-level key of the YAML file.
        path: YAML file; None reads ``agents/hyperparams/<algo>.yaml``.
        overrides: Entries replacing the file's (``policy_kwargs`` is merged key by key).

    Returns:
        Plain data (the resolved config, as saved in a run's ``config.yml``).
    """
    import yaml

    algo = check_algo(algo)
    p = pathlib.Path(path) if path is not None else hyperparams_path(algo)
    with open(p) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict) or env_id not in data:
        keys = sorted(data) if isinstance(data, dict) else []
        raise KeyError(f"{p} has no entry for {env_id!r} (entries: {keys})")
    hp = copy.deepcopy(data[env_id]) or {}
    if not isinstance(hp, dict):
        raise TypeError(f"{p}: the entry of {env_id!r} must be a mapping, got {type(hp).__name__}")
    overrides = dict(overrides or {})
    if "action_noise" in overrides and not {"noise_type", "noise_std"} & set(overrides):
        hp.pop("noise_type", None)  # an override in the older form replaces the file's rl-zoo3 noise keys
        hp.pop("noise_std", None)
    elif {"noise_type", "noise_std"} & set(overrides) and "action_noise" not in overrides:
        hp.pop("action_noise", None)
    for k, v in overrides.items():
        if k == "policy_kwargs" and isinstance(v, Mapping) and isinstance(hp.get(k), Mapping):
            hp[k] = {**hp[k], **dict(v)}
        else:
            hp[k] = copy.deepcopy(v)
    validate_hyperparams(algo, hp)
    return hp


def validate_hyperparams(algo: str, hp: Mapping[str, Any]) -> None:
    """Raise ValueError/TypeError for unknown keys, activations, policy_kwargs, schedules or noise specs.

    Checks names and forms (importing SB3 to read the constructor signature); SB3 checks the values when the
    model is built.
    """
    algo = check_algo(algo)
    allowed = _constructor_keys(algo) | RUN_KEYS | {"action_noise"}
    for k in hp:
        if k in ("env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"):
            raise ValueError(f"{k!r} is set by the training code, not by the hyperparameter file")
        if k == "zero_action_init":
            raise ValueError(f"zero_action_init is no longer a hyperparameter: write 'callback: {ZERO_ACTION_INIT}' "
                             "(or 'callback: null' for SB3's own initialisation)")
        if k not in allowed:
            close = difflib.get_close_matches(k, sorted(allowed), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown {ALGOS[algo]} hyperparameter {k!r}.{hint}")
    pk = hp.get("policy_kwargs", {}) or {}
    if not isinstance(pk, Mapping):
        raise TypeError(f"policy_kwargs must be a mapping, got {pk!r}")
    bad = set(pk) - POLICY_KWARGS
    if bad:
        raise ValueError(f"policy_kwargs {sorted(bad)} are not allowed from YAML; allowed: {sorted(POLICY_KWARGS)}")
    if "activation_fn" in pk:
        activation_name(pk["activation_fn"])
    if "net_arch" in pk:
        _check_net_arch(pk["net_arch"])
    if "learning_rate" in hp:
        schedule(hp["learning_rate"], "learning_rate")
    if "action_noise" in hp and hp["action_noise"] is not None:
        _check_noise(hp["action_noise"])
    _check_zoo_noise(algo, hp)
    zero_action_init(hp)
    if "env_kwargs" in hp and not isinstance(hp["env_kwargs"], Mapping):
        raise TypeError(f"env_kwargs must be a mapping, got {hp['env_kwargs']!r}")
    if "n_envs" in hp and not (isinstance(hp["n_envs"], int) and hp["n_envs"] >= 1):
        raise ValueError(f"n_envs must be an integer >= 1, got {hp['n_envs']!r}")
    if "n_timesteps" in hp and not (isinstance(hp["n_timesteps"], (int, float)) and hp["n_timesteps"] >= 1):
        raise ValueError(f"n_timesteps must be a number >= 1, got {hp['n_timesteps']!r}")
    if "normalize" in hp:
        if hp["normalize"] is not False:
            normalize_options(hp["normalize"])


def zero_action_init(hp: Mapping[str, Any]) -> bool:
    """Whether ``hp`` asks for the zero-action initialisation: its ``callback`` names :data:`ZERO_ACTION_INIT`.

    ``callback`` is rl-zoo3's key: a dotted class path, ``{path: {kwargs}}``, a list of those, or null. The
    project's training understands only :data:`ZERO_ACTION_INIT` (any other path raises ValueError: it imports
    nothing by name) and applies it with :func:`zero_action_layer` when the model is built.
    """
    spec = hp.get("callback")
    if spec is None:
        return False
    items = spec if isinstance(spec, list) else [spec]
    found = False
    for item in items:
        name: Any = item
        kwargs: Any = {}
        if isinstance(item, Mapping) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
        if name != ZERO_ACTION_INIT or not (kwargs is None or (isinstance(kwargs, Mapping)
                                                                and set(kwargs) <= {"verbose"})):
            raise ValueError(f"callback {item!r} is not supported by the project's training; the only callback is "
                             f"{ZERO_ACTION_INIT!r} (optionally {{{ZERO_ACTION_INIT}: {{verbose: 1}}}})")
        found = True
    return found


def activation_name(name: Any) -> str:
    """``name`` if it is in :data:`ACTIVATIONS` (case-insensitive), else ValueError (no import by name)."""
    key = str(name).lower()
    if not isinstance(name, str) or key not in ACTIVATIONS:
        raise ValueError(f"unknown activation_fn {name!r}; allowed: {sorted(ACTIVATIONS)}")
    return key


def _check_net_arch(arch: Any) -> None:
    def ok_list(x: Any) -> bool:
        return isinstance(x, list) and all(isinstance(n, int) and n > 0 for n in x)

    if ok_list(arch):
        return
    if isinstance(arch, Mapping) and set(arch) <= {"pi", "vf", "qf"} and all(ok_list(v) for v in arch.values()):
        return
    raise ValueError(f"net_arch must be a list of layer widths or a mapping pi/vf/qf -> list, got {arch!r}")


def _check_noise(spec: Any) -> None:
    if not (isinstance(spec, Mapping) and spec.get("type") in ("normal", "ornstein-uhlenbeck")
            and isinstance(spec.get("sigma"), (int, float)) and spec["sigma"] > 0 and set(spec) <= {"type", "sigma"}):
        raise ValueError(f"action_noise must be {{type: normal | ornstein-uhlenbeck, sigma: > 0}}, got {spec!r}")


def _check_zoo_noise(algo: str, hp: Mapping[str, Any]) -> None:
    has_type, has_std = hp.get("noise_type") is not None, hp.get("noise_std") is not None
    if not (has_type or has_std):
        return
    if "action_noise" not in _constructor_keys(algo):
        raise ValueError(f"noise_type/noise_std: {ALGOS[algo]} takes no action noise")
    if has_type != has_std:
        raise ValueError("noise_type and noise_std go together (rl-zoo3 reads both), got only "
                         + ("noise_type" if has_type else "noise_std"))
    if hp.get("action_noise") is not None:
        raise ValueError("give the exploration noise either as noise_type/noise_std or as action_noise, not both")
    std = hp["noise_std"]
    if hp["noise_type"] not in NOISE_TYPES or isinstance(std, bool) or not isinstance(std, (int, float)) or std <= 0:
        raise ValueError(f"noise_type must be one of {NOISE_TYPES} and noise_std a number > 0, "
                         f"got {hp['noise_type']!r}, {std!r}")


def schedule(value: Any, name: str = "learning_rate") -> float | Callable[[float], float]:
    """A constant (number) or ``"lin_<x>"``: SB3's progress-remaining schedule ``x * progress``."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a number or 'lin_<number>', got {value!r}")
    if isinstance(value, (int, float)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0, got {value!r}")
        return float(value)
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            x = float(value[4:])
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x > 0):
            raise ValueError(f"{name}: 'lin_<x>' needs a positive number x, got {value!r}")
        return _Linear(x)
    raise TypeError(f"{name} must be a number or 'lin_<number>', got {value!r} (write floats as 3.0e-4 in YAML)")


class _Linear:
    """Linear decay ``x * progress_remaining`` (a class, so saved models pickle it)."""

    def __init__(self, x: float) -> None:
        self.x = x

    def __call__(self, progress_remaining: float) -> float:
        return self.x * progress_remaining


def algo_class(algo: str) -> Any:
    """The SB3 (or sb3-contrib) class of ``algo`` (imports the library only now)."""
    name = check_algo(algo)
    if name in CONTRIB_ALGOS:
        import sb3_contrib

        return getattr(sb3_contrib, ALGOS[name])
    import stable_baselines3

    return getattr(stable_baselines3, ALGOS[name])


def _constructor_keys(algo: str) -> set[str]:
    """Keyword names of the algorithm class's ``__init__`` (imports SB3 / sb3-contrib)."""
    cls = algo_class(algo)
    return {p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "args", "kwargs")}


def model_kwargs(algo: str, hp: Mapping[str, Any], n_actions: int = 4) -> dict[str, Any]:
    """SB3 constructor keywords from validated plain-data hyperparameters (maps names to torch objects)."""
    import numpy as np
    import torch

    algo = check_algo(algo)
    kw = {k: copy.deepcopy(v) for k, v in hp.items() if k not in RUN_KEYS}
    pk = dict(kw.get("policy_kwargs") or {})
    if "activation_fn" in pk:
        pk["activation_fn"] = getattr(torch.nn, ACTIVATIONS[activation_name(pk["activation_fn"])])
    if pk:
        kw["policy_kwargs"] = pk
    if "learning_rate" in kw:
        kw["learning_rate"] = schedule(kw["learning_rate"])
    if isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    noise = kw.pop("action_noise", None)
    if hp.get("noise_type") is not None:
        noise = {"type": hp["noise_type"], "sigma": hp["noise_std"]}
    if noise is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = NormalActionNoise if noise["type"] == "normal" else OrnsteinUhlenbeckActionNoise
        kw["action_noise"] = cls(mean=np.zeros(n_actions), sigma=float(noise["sigma"]) * np.ones(n_actions))
    kw.setdefault("policy", "MlpPolicy")
    return kw


def make_model(algo: str, env: Any, hp: Mapping[str, Any], seed: int, verbose: int = 0,
               tensorboard_log: str | None = None, asymmetric: bool = False) -> Any:
    """Build the SB3 model of ``algo`` on ``env`` (a VecEnv) with hyperparameters ``hp``, on the CPU.

    Args:
        algo: A key of :data:`ALGOS` (``"ppo"``, ``"sac"``, ``"td3"``, ``"tqc"``, ``"crossq"``).
        env: The training VecEnv (:func:`agents.envs.make_vec_env`).
        hp: Validated hyperparameters (:func:`read_hyperparams`); run keys are ignored here.
        seed: Seed of the model (torch, its action-space sampling, the env's first reset).
        verbose: SB3 verbosity.
        tensorboard_log: SB3 tensorboard folder (needs tensorboard installed), or None.
        asymmetric: Use :func:`agents.asymmetric.asymmetric_policy` (the critic also sees the privileged entries
            that :class:`agents.asymmetric.VecPrivileged` appends; the actor has them masked) instead of the YAML's
            ``policy``; its ``policy_kwargs`` still apply.

    Returns:
        The untrained model.
    """
    validate_hyperparams(algo, hp)
    cls = algo_class(algo)
    kw = model_kwargs(algo, hp, int(env.action_space.shape[0]))
    if asymmetric:
        from agents.asymmetric import asymmetric_policy

        kw["policy"] = asymmetric_policy(algo)
    model = cls(env=env, seed=seed, device="cpu", verbose=verbose, tensorboard_log=tensorboard_log, **kw)
    if zero_action_init(hp):  # what agents.callbacks.ZeroActionInit does under rl-zoo3, applied at build time
        zero_action_layer(model)
    return model


def zero_action_layer(model: Any) -> None:
    """Zero the weights and bias of the layer that outputs the (mean) action of a PPO, SAC, TD3, TQC or CrossQ policy.

    The initial deterministic action is then exactly 0 for every observation: the prior itself for a residual
    agent (the usual initialisation of residual RL, e.g. Silver et al. 2018), hover thrust for an agent from
    scratch. Gradients still reach that layer (its input is nonzero), so learning starts from there. PPO's
    exploration (``log_std``), SAC's ``log_std`` head and the critics are left as SB3 initialises them.

    A YAML entry asks for it with ``callback: agents.callbacks.ZeroActionInit``: :func:`make_model` calls this
    right after building the model, and under rl-zoo3 :class:`agents.callbacks.ZeroActionInit` calls it when
    ``learn`` starts.
    """
    import torch

    policy = model.policy
    if hasattr(policy, "action_net"):  # PPO / A2C
        layers = [policy.action_net]
    elif hasattr(policy, "actor_target"):  # TD3: mu = Sequential(..., Linear, Tanh)
        layers = [m for m in policy.actor.mu if isinstance(m, torch.nn.Linear)][-1:]
    else:  # SAC, TQC, CrossQ: actor.mu is the mean's Linear (a Sequential(Linear, Hardtanh) with gSDE)
        mu = policy.actor.mu
        layers = [m for m in mu.modules() if isinstance(m, torch.nn.Linear)][-1:]
    with torch.no_grad():
        for layer in layers:
            layer.weight.zero_()
            layer.bias.zero_()
    if hasattr(policy, "actor_target"):
        policy.actor_target.load_state_dict(policy.actor.state_dict())
