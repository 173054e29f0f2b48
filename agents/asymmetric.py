"""Asymmetric actor-critic: the critic also sees the true wind and plant parameters, the actor does not.

The wind is never observed and the plant is randomised per episode (docs/tasks.md#what-the-agent-sees), so a
critic that knows them can tell a bad action from bad luck, while the deployed actor stays a function of what a
real vehicle measures. :class:`VecPrivileged` appends :data:`PRIVILEGED` (read from the batched engine after
every step) to the training observations; the policies of :func:`asymmetric_policy` give the actor a
:class:`MaskedExtractor` that zeroes those entries (after VecNormalize), and the critic the full vector. At
evaluation the privileged entries are unknown and irrelevant to the actor: :class:`PadPrivileged` appends zeros.

Supported: PPO, SAC, TD3 (SB3) and TQC, CrossQ (sb3-contrib); recurrent policies are not (their LSTM sits
between the extractor and both heads).

One approximation, documented: the privileged part of an episode's *terminal* observation is read after the
engine has already reset that vehicle, so it describes the next episode; it only enters the critic's bootstrap
on a time-limit truncation, where the wind and the plant of the next episode are statistically the same.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import torch as th
from gymnasium import spaces
from sb3_contrib.crossq.policies import CrossQPolicy
from sb3_contrib.tqc.policies import TQCPolicy
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, get_flattened_obs_dim
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy

from quav_gym import params as P

#: The privileged entries, in order: wind at the vehicle / 5 m/s, then log(true / base) of plant parameters.
PRIVILEGED: tuple[str, ...] = ("wind_x", "wind_y", "wind_z", "log_m", "log_ixx", "log_iyy", "log_izz", "log_k1",
                               "log_k2", "log_k3", "log_kp", "log_tau_m")
_PARAM_INDEX = (P.P_M, P.P_IXX, P.P_IYY, P.P_IZZ, P.P_K1, P.P_K1 + 1, P.P_K1 + 2, P.P_KP, P.P_TAU_M)
#: Algorithms whose policies :func:`asymmetric_policy` builds.
ASYMMETRIC_ALGOS = ("ppo", "sac", "td3", "tqc", "crossq")
WIND_SCALE = 5.0  # m/s: the default task's mean wind is 3-6 m/s, so entries are of order 1


def find_engine(venv: Any) -> Any:
    """The batched engine under a chain of SB3 VecEnv wrappers and the Gymnasium adapter, or TypeError."""
    v = venv
    while v is not None:
        if hasattr(v, "engine"):
            return v.engine
        v = getattr(v, "venv", None) or getattr(v, "env", None)
    raise TypeError("asymmetric critic: the training env is not the project's batched engine "
                    "(agents.envs.make_vec_env builds it); its true wind and parameters are unknown")


def privileged_features(engine: Any) -> npt.NDArray[np.float32]:
    """(N, len(PRIVILEGED)) the engine's current wind at each vehicle and its true plant against the task's base.

    The base is the plant before randomisation (``engine.plant_base``), not the controllers' nominal model (whose
    drag is the book's), so each entry is the episode's draw: 0 at the centre, -0.36..+0.26 for a +-30 % factor.
    """
    p_nom = engine.plant_base.to_array()
    idx = list(_PARAM_INDEX)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.log(engine.p[:, idx] / p_nom[idx])
    ratios = np.where(np.isfinite(ratios), ratios, 0.0)  # a parameter whose nominal is 0 is not randomised
    return np.concatenate([engine.wind / WIND_SCALE, ratios], axis=1).astype(np.float32)


class VecPrivileged(VecEnvWrapper):
    """Append :func:`privileged_features` to every observation (training only; module docstring)."""

    def __init__(self, venv: VecEnv) -> None:
        base = venv.observation_space
        if not (isinstance(base, spaces.Box) and len(base.shape) == 1):
            raise TypeError(f"VecPrivileged needs a flat Box observation space, got {base}")
        self.engine = find_engine(venv)
        m = len(PRIVILEGED)
        low = np.concatenate([base.low, np.full(m, -np.inf)]).astype(np.float32)
        high = np.concatenate([base.high, np.full(m, np.inf)]).astype(np.float32)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))

    def _append(self, obs: Any) -> npt.NDArray[np.float32]:
        return np.concatenate([np.asarray(obs, np.float32), privileged_features(self.engine)], axis=1)

    def reset(self) -> npt.NDArray[np.float32]:
        """Reset and append the privileged entries."""
        return self._append(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        """Step and append the privileged entries (terminal observations too: module docstring)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        if np.any(dones):
            feats = privileged_features(self.engine)
            for i in np.flatnonzero(dones):
                term = infos[i].get("terminal_observation")
                if term is not None:
                    infos[i]["terminal_observation"] = np.concatenate([np.asarray(term, np.float32), feats[i]])
        return self._append(obs), rewards, dones, infos


class PadPrivileged:
    """An asymmetric model's ``predict`` on plain observations: zeros where the critic's privileged entries were.

    Args:
        inner: The loaded model (or anything with SB3's ``predict``).
    """

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Append zeros (the actor masks those entries) and ask the inner policy."""
        obs = np.asarray(observation, np.float32)
        pad = np.zeros((*obs.shape[:-1], len(PRIVILEGED)), np.float32)
        return self.inner.predict(np.concatenate([obs, pad], axis=-1), state=state, episode_start=episode_start,
                                  deterministic=deterministic)


def check_asymmetric(algo: str) -> str:
    """``algo`` if an asymmetric critic can be built for it, else ValueError naming the algorithm."""
    name = str(algo).lower()
    if name not in ASYMMETRIC_ALGOS:
        raise ValueError(f"asymmetric critic: algorithm {algo!r} cannot use one (its actor and critic share the "
                         f"features or a recurrent core); supported: {list(ASYMMETRIC_ALGOS)}")
    return name


class MaskedExtractor(BaseFeaturesExtractor):
    """Flatten, then zero the last ``n_privileged`` entries: the actor's view of an asymmetric policy."""

    def __init__(self, observation_space: spaces.Space[Any], n_privileged: int) -> None:
        dim = get_flattened_obs_dim(observation_space)
        super().__init__(observation_space, dim)
        mask = th.ones(dim)
        mask[dim - n_privileged:] = 0.0
        self.mask: th.Tensor
        self.register_buffer("mask", mask)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """The flattened observations with the privileged entries zeroed."""
        return th.flatten(observations, 1) * self.mask


class _Asymmetric:
    """Mixin: the actor gets a :class:`MaskedExtractor`, the critic its own full view (never shared)."""

    observation_space: spaces.Space[Any]
    features_extractor: Any
    pi_features_extractor: Any

    def __init__(self, *args: Any, n_privileged: int = len(PRIVILEGED), **kwargs: Any) -> None:
        if isinstance(n_privileged, bool) or not (isinstance(n_privileged, int) and n_privileged >= 1):
            raise ValueError(f"n_privileged must be an integer >= 1, got {n_privileged!r}")
        self.n_privileged = n_privileged
        kwargs["share_features_extractor"] = False  # the critic needs its own, unmasked, view
        super().__init__(*args, **kwargs)
        if isinstance(self, ActorCriticPolicy):  # PPO: swap the actor's extractor (no parameters: optimiser intact)
            self.features_extractor = MaskedExtractor(self.observation_space, n_privileged)
            self.pi_features_extractor = self.features_extractor

    def make_actor(self, features_extractor: Any = None) -> Any:
        """The off-policy actor, always on its own masked extractor."""
        return super().make_actor(MaskedExtractor(self.observation_space, self.n_privileged))  # type: ignore[misc]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data: dict[str, Any] = super()._get_constructor_parameters()  # type: ignore[misc]
        data["n_privileged"] = self.n_privileged
        data.pop("share_features_extractor", None)
        return data


class AsymmetricActorCriticPolicy(_Asymmetric, ActorCriticPolicy):
    """PPO's MlpPolicy with an asymmetric critic."""


class AsymmetricSACPolicy(_Asymmetric, SACPolicy):
    """SAC's MlpPolicy with an asymmetric critic."""


class AsymmetricTD3Policy(_Asymmetric, TD3Policy):
    """TD3's MlpPolicy with an asymmetric critic."""


class AsymmetricTQCPolicy(_Asymmetric, TQCPolicy):
    """TQC's MlpPolicy (sb3-contrib) with an asymmetric critic."""


class AsymmetricCrossQPolicy(_Asymmetric, CrossQPolicy):
    """CrossQ's MlpPolicy (sb3-contrib) with an asymmetric critic."""


#: Algorithm name -> its asymmetric policy class.
POLICIES: dict[str, type] = {"ppo": AsymmetricActorCriticPolicy, "sac": AsymmetricSACPolicy,
                             "td3": AsymmetricTD3Policy, "tqc": AsymmetricTQCPolicy, "crossq": AsymmetricCrossQPolicy}


def asymmetric_policy(algo: str) -> type:
    """The policy class of ``algo`` whose actor masks the privileged entries.

    Use with ``policy_kwargs={"n_privileged": len(PRIVILEGED)}`` (the default).
    """
    return POLICIES[check_asymmetric(algo)]
