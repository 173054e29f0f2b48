"""SB3 callbacks named by dotted path in ``agents/hyperparams/*.yaml`` (rl-zoo3's ``callback`` hyperparameter).

``callback: agents.callbacks.ZeroActionInit`` in a YAML entry zeroes the layer that outputs the policy's (mean)
action before the first update, so the initial deterministic action is 0: exactly the prior for a residual agent
(``QuavWindResidual-v0`` / ``quav train --prior ...``), hover thrust for an agent from scratch.

* rl-zoo3 (``python -m rl_zoo3.train ... --conf-file agents/hyperparams/ppo.yaml``) builds the model, then
  instantiates this class and passes it to ``model.learn``; SB3 calls :meth:`ZeroActionInit._init_callback`
  inside ``learn``'s setup, before the first environment step of training.
* The project's own training (:func:`agents.algos.make_model`) recognises the same entry and calls
  :func:`agents.algos.zero_action_layer` on the model right after building it (as it always did); the callback
  class itself is not run there. Zeroing draws no random numbers, so both orders give the same model.

This module imports Stable-Baselines3 (and torch) when it is imported: only training code and rl-zoo3 import it.
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback

from agents.algos import ZERO_ACTION_INIT, zero_action_layer

__all__ = ["ZERO_ACTION_INIT", "ZeroActionInit"]


class ZeroActionInit(BaseCallback):
    """Zero the policy's action layer (weights and bias) once, when training of a fresh model starts.

    See :func:`agents.algos.zero_action_layer` for what is zeroed for PPO, SAC and TD3. A model that has
    already been updated (``model._n_updates > 0``, e.g. rl-zoo3's ``--trained-agent`` to continue training)
    is left untouched, so resuming never wipes a trained policy.

    Args:
        verbose: 1 (default) prints a line when the layer is zeroed (or skipped); 0 is silent.
    """

    def __init__(self, verbose: int = 1) -> None:
        super().__init__(verbose)
        self.applied = False

    def _init_callback(self) -> None:
        if self.applied:
            return
        if int(getattr(self.model, "_n_updates", 0)) > 0:
            if self.verbose:
                print("ZeroActionInit: the model has been trained already; action layer left as loaded")
            return
        zero_action_layer(self.model)
        self.applied = True
        if self.verbose:
            print("ZeroActionInit: action layer zeroed (initial mean action 0)")

    def _on_step(self) -> bool:
        return True
