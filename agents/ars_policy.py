"""The policy of an ARS residual agent (:mod:`agents.ars`), saved as an sb3-contrib ARS model.

The agent's residual is a linear map, without bias, of its normalised observation z, of copies of z modulated
by the time since reset, and optionally of an open-loop basis of that time:

    features = [z, z * exp(-t / tau_1), ..., z * exp(-t / tau_k), h_j(t) * z_i for each knot j and input i,
                s * h_0(t), ..., s * h_(m-1)(t)],
    residual = clip(W @ features, -1, 1)

or, with a feedback bound b < 1, ``clip(clip(W_fb @ features_fb, -b, b) + W_ff @ features_ff, -1, 1)``: the
feedback part (every feature but the time basis) is held to b of the box and only the feedforward may use the
rest.

h_j is the hat function of width dt centred at j * dt (1 there, 0 from one knot away), so the basis part of
W @ features is a piecewise-linear function of time through the first (m - 1) * dt seconds and zero from m * dt
on: a feedforward the same for every episode, through the catch-up. Its height s sets how fast random search
moves it (the same weight perturbation moves the residual s times as much).

The products h_j(t) * z_i over a chosen set of inputs i (``knot_inputs``, indices into z; none by default) make the
feedback on those inputs time-varying: its gain on z_i is a piecewise-linear function of time through the catch-up,
zero from m * dt on. They let the correction of the catch-up depend on what the episode has shown so far (the
errors, the prior's disturbance estimates), where the basis alone is the same correction in every episode. They
count as feedback for the feedback bound. Their height ``knot_input_scale`` plays the part s plays for the basis.

Without the plain copy z (``plain=False``) every feature fades with the clock, so the agent becomes its prior once
the catch-up is over.

``z`` is the residual observation (:mod:`agents.residual`) through the run's VecNormalize statistics, and t [s]
is the prior's clock, recovered from its normalised entry, the last one. The modulated copies let the feedback
differ between the catch-up from rest at the start of an episode and the rest of it. W = 0 is the prior itself.

:class:`ClockModulatedARSPolicy` is an ``sb3_contrib.ARS`` policy, so ``ARS.load`` and
:func:`agents.policies.load_sb3` (algorithm ``"ars"``) load a saved run like any other SB3 model.
:func:`batch_residuals` applies a different W to each row of a batch. The trainer uses it to fly every candidate
of an iteration at once. It runs the policy's own feature extractor, so the one computation it adds is the product
W @ features, through the same torch call as the policy's linear layer (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
import torch as th
from gymnasium import spaces
from sb3_contrib import ARS
from sb3_contrib.ars.policies import ARSPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from agents.residual import CLOCK_SCALE


class ClockModulated(BaseFeaturesExtractor):
    """The policy's features of a normalised observation z (module docstring).

    In order: ``z`` (if plain), ``z * exp(-t / tau)`` for each tau, ``h_j(t) * z_i`` for each knot j and knot input i,
    ``knot_scale * h_j(t)`` for each knot. z is a normalised observation whose last entry is the clock.

    Args:
        observation_space: The (normalised) observation space; its last entry is the prior's clock.
        taus: Time constants [s] of the modulated copies (empty: none).
        clock_mean: Mean of the raw clock entry in the run's statistics (t / CLOCK_SCALE).
        clock_std: ``sqrt(var + eps)`` of the raw clock entry in the run's statistics.
        knots: Hat functions of the open-loop time basis (0: none).
        knot_dt: Their spacing and half-width [s].
        knot_scale: Their height.
        plain: Whether z itself is a feature (False: only its modulated copies and the basis).
        knot_inputs: Indices into z of the inputs whose products with each hat function are features (needs knots).
        knot_input_scale: Height of those products (their weights' step size, as knot_scale for the basis).

    Raises:
        ValueError: A knot input outside z, repeated, or given without knots.
    """

    def __init__(self, observation_space: spaces.Box, taus: Sequence[float] = (), clock_mean: float = 0.0,
                 clock_std: float = 1.0, knots: int = 0, knot_dt: float = 0.1, knot_scale: float = 1.0,
                 plain: bool = True, knot_inputs: Sequence[int] = (), knot_input_scale: float = 1.0) -> None:
        dim = int(observation_space.shape[0])
        inputs = tuple(int(i) for i in knot_inputs)
        if inputs and not knots:
            raise ValueError("knot_inputs need knots: they are multiplied by the hat functions")
        if len(set(inputs)) != len(inputs) or not all(0 <= i < dim for i in inputs):
            raise ValueError(f"knot_inputs must be distinct indices into the residual observation (0..{dim - 1}), "
                             f"got {list(inputs)}")
        super().__init__(observation_space,
                         features_dim=dim * (int(plain) + len(taus)) + int(knots) * (1 + len(inputs)))
        self.plain = bool(plain)
        self.taus = tuple(float(t) for t in taus)
        self.clock_mean = float(clock_mean)
        self.clock_std = float(clock_std)
        self.knots = int(knots)
        self.knot_dt = float(knot_dt)
        self.knot_scale = float(knot_scale)
        self.knot_inputs = inputs
        self.knot_input_scale = float(knot_input_scale)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        """The features of a batch of normalised observations (n, dim) -> (n, features_dim)."""
        if self.plain and not self.taus and not self.knots:
            return observations.clone()  # a fresh tensor, as below: see batch_residuals
        t = (observations[:, -1:] * self.clock_std + self.clock_mean) * CLOCK_SCALE  # s
        parts = [observations] if self.plain else []
        parts += [observations * th.exp(-t / tau) for tau in self.taus]
        if self.knots:
            centres = th.arange(self.knots, dtype=observations.dtype) * self.knot_dt  # s
            hats = th.clamp(1.0 - th.abs(t - centres) / self.knot_dt, min=0.0)  # (n, knots)
            if self.knot_inputs:  # knot-major: h_0 * z_i for every input, then h_1 * z_i, ...
                inputs = observations[:, list(self.knot_inputs)]
                products = (hats[:, :, None] * inputs[:, None, :]).reshape(len(observations), -1)
                parts.append(self.knot_input_scale * products)
            parts.append(self.knot_scale * hats)
        return th.cat(parts, dim=1)


def linear_residual(features: th.Tensor, weight: th.Tensor, knots: int, feedback_bound: float) -> th.Tensor:
    """W @ features before the box clip (module docstring): its first part held to +-feedback_bound if that is < 1.

    The one computation of the policy's output, for the saved policy and :func:`batch_residuals` alike. With no
    bound (1) it is the policy's plain linear layer, bit for bit.
    """
    if feedback_bound >= 1.0 or not knots:
        return th.nn.functional.linear(features, weight)
    n = features.shape[1] - knots
    feedback = th.clamp(th.nn.functional.linear(features[:, :n], weight[:, :n]), -feedback_bound, feedback_bound)
    return feedback + th.nn.functional.linear(features[:, n:], weight[:, n:])


class ClockModulatedARSPolicy(ARSPolicy):
    """sb3-contrib's linear ARS policy (no bias, output clipped to the box) on :class:`ClockModulated` features.

    Its weights start at zero: a fresh policy is the prior.

    Args:
        observation_space: The residual observation space (last entry: the prior's clock).
        action_space: The residual's box.
        taus: Time constants [s] of the clock-modulated copies.
        clock_mean: As :class:`ClockModulated`.
        clock_std: As :class:`ClockModulated`.
        knots: As :class:`ClockModulated`.
        knot_dt: As :class:`ClockModulated`.
        knot_scale: As :class:`ClockModulated`.
        plain: As :class:`ClockModulated`.
        feedback_bound: Bound of the feedback part of the output, in (0, 1] of the box (1: none; module docstring).
        knot_inputs: As :class:`ClockModulated`.
        knot_input_scale: As :class:`ClockModulated`.
    """

    def __init__(self, observation_space: spaces.Box, action_space: spaces.Box, taus: Sequence[float] = (),
                 clock_mean: float = 0.0, clock_std: float = 1.0, knots: int = 0, knot_dt: float = 0.1,
                 knot_scale: float = 1.0, plain: bool = True, feedback_bound: float = 1.0,
                 knot_inputs: Sequence[int] = (), knot_input_scale: float = 1.0) -> None:
        super().__init__(observation_space, action_space, net_arch=[], with_bias=False, squash_output=False)
        self.features_extractor = ClockModulated(observation_space, taus, clock_mean, clock_std, knots, knot_dt,
                                                 knot_scale, plain, knot_inputs, knot_input_scale)
        self.features_dim = self.features_extractor.features_dim
        linear = nn.Linear(self.features_dim, int(action_space.shape[0]), bias=False)
        nn.init.zeros_(linear.weight)
        self.action_net = nn.Sequential(linear)
        self.feedback_bound = float(feedback_bound)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """The residual before the box clip (SB3's predict clips it), (n, action_dim)."""
        features = self.extract_features(obs, self.features_extractor)
        return linear_residual(features, self._linear().weight, self._knots(), self.feedback_bound)

    def _knots(self) -> int:
        fx = self.features_extractor
        assert isinstance(fx, ClockModulated)
        return fx.knots

    def _get_constructor_parameters(self) -> dict[str, Any]:
        fx = self.features_extractor
        assert isinstance(fx, ClockModulated)
        return {"observation_space": self.observation_space, "action_space": self.action_space, "taus": fx.taus,
                "clock_mean": fx.clock_mean, "clock_std": fx.clock_std, "knots": fx.knots, "knot_dt": fx.knot_dt,
                "knot_scale": fx.knot_scale, "plain": fx.plain, "feedback_bound": self.feedback_bound,
                "knot_inputs": fx.knot_inputs, "knot_input_scale": fx.knot_input_scale}

    def _linear(self) -> nn.Linear:
        layer = self.action_net[0]
        assert isinstance(layer, nn.Linear)
        return layer

    @property
    def weights(self) -> npt.NDArray[np.float32]:
        """W, (action_dim, features_dim)."""
        return self._linear().weight.detach().cpu().numpy().copy()

    def set_weights(self, weights: npt.ArrayLike) -> None:
        """Set W (action_dim, features_dim); ValueError on another shape or a non-finite entry."""
        w = np.asarray(weights, dtype=np.float32)
        want = tuple(self._linear().weight.shape)
        if w.shape != want or not np.all(np.isfinite(w)):
            raise ValueError(f"ARS weights must be a finite array of shape {want}, got shape {w.shape}")
        with th.no_grad():
            self._linear().weight.copy_(th.as_tensor(w))


def batch_residuals(policy: ClockModulatedARSPolicy, normalised: npt.ArrayLike, weights: npt.ArrayLike,
                    rows_per: int) -> npt.NDArray[np.float32]:
    """Residuals (n, action_dim), clipped to [-1, 1], with a weight matrix per block of ``rows_per`` rows.

    Block k (rows k * rows_per .. (k + 1) * rows_per - 1) flies weights[k] (action_dim, features_dim), so
    n = len(weights) * rows_per. Each block goes through the policy's own output computation
    (:func:`linear_residual`), so a row flies exactly what the saved policy with those weights would.
    """
    w = th.as_tensor(np.asarray(weights, dtype=np.float32))
    with th.no_grad():
        f = policy.features_extractor(th.as_tensor(np.asarray(normalised, dtype=np.float32)))
        if f.shape[0] != w.shape[0] * rows_per:
            raise ValueError(f"{f.shape[0]} rows for {w.shape[0]} weight sets of {rows_per} rows each")
        # Each block is copied to a fresh tensor first: the float32 product of the BLAS kernels depends on the
        # operands' memory alignment in its last bits, and the saved policy multiplies fresh tensors.
        out = th.cat([linear_residual(f[k * rows_per:(k + 1) * rows_per].clone(), w[k].clone(), policy._knots(),
                                      policy.feedback_bound) for k in range(w.shape[0])])
    return np.clip(out.numpy(), -1.0, 1.0)


class SpacesEnv(gym.Env):  # type: ignore[type-arg]
    """A stand-in env that only has the spaces (SB3 builds models and VecNormalize from an env); never stepped."""

    def __init__(self, observation_space: spaces.Box, action_space: spaces.Box) -> None:
        self.observation_space = observation_space
        self.action_space = action_space


def make_model(observation_space: spaces.Box, action_space: spaces.Box, taus: Sequence[float], clock_mean: float,
               clock_std: float, seed: int, knots: int = 0, knot_dt: float = 0.1, knot_scale: float = 1.0,
               plain: bool = True, feedback_bound: float = 1.0, knot_inputs: Sequence[int] = (),
               knot_input_scale: float = 1.0) -> Any:
    """A fresh ``sb3_contrib.ARS`` model (zero weights) of :class:`ClockModulatedARSPolicy` on these spaces.

    The model is only a container: :mod:`agents.ars` trains its weights on the batched engine and saves it.
    """
    return ARS(ClockModulatedARSPolicy, SpacesEnv(observation_space, action_space), seed=seed, device="cpu",
               policy_kwargs={"taus": tuple(taus), "clock_mean": float(clock_mean), "clock_std": float(clock_std),
                              "knots": int(knots), "knot_dt": float(knot_dt), "knot_scale": float(knot_scale),
                              "plain": bool(plain), "feedback_bound": float(feedback_bound),
                              "knot_inputs": tuple(int(i) for i in knot_inputs),
                              "knot_input_scale": float(knot_input_scale)})
