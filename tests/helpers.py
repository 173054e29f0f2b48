"""Shared test helpers: fly a controller in a scenario through the public env + ControllerPolicy path."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0)
from agents.policies import ControllerPolicy
from agents.rollout import rollout
from quav_gym import scenarios
from quav_gym.dynamics import State, divergence
from quav_gym.engine import Engine, SimConfig

#: Env kwargs of calm air on the nominal plant.
CALM = {"wind_mean": 0.0, "turbulence": "none", "gusts": [], "randomize": False}


def fly(controller: Any, scenario: str = "default", seed: int = 0, controller_kwargs: dict[str, Any] | None = None,
        options: dict[str, Any] | None = None, **env_kwargs: Any) -> dict[str, Any]:
    """Fly ``controller`` (registry id or instance) in ``scenario`` and return the episode log of
    :func:`agents.rollout.rollout` (arrays ``t, pos, ref_pos, euler, euler_ref, wrench, action, ...`` and
    ``termination``), plus ``"pos_err"`` = ||pos - ref_pos|| per sample."""
    env = gym.make("QuavWind-v0", scenario=scenario, **env_kwargs)
    policy = ControllerPolicy(controller, env, **(controller_kwargs or {}))
    log = rollout(env, policy, seed=seed, options=options)
    log["pos_err"] = np.linalg.norm(log["pos"] - log["ref_pos"], axis=1)
    log["policy"] = policy
    env.close()
    return log


def hover_offset_log(controller: Any, seconds: float = 10.0, ctrl_dt: float = 0.01, offset: float = 0.5,
                     tilt: float = 0.2, controller_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """Hover at (0, 0, 5) m in calm air on the full (realistic) model, starting ``offset`` m away (along
    (1, -1, 1)/sqrt(3)) with a ``tilt`` rad tilt (split over roll and pitch) and a ``tilt`` rad yaw error."""
    d = offset / np.sqrt(3.0)
    a = tilt / np.sqrt(2.0)
    return fly(controller, "hover", episode_s=seconds, ctrl_dt=ctrl_dt, controller_kwargs=controller_kwargs,
               options={"init_pos": [d, -d, 5.0 + d], "init_euler": [a, -a, tilt]}, **CALM)


class DirectSim:
    """One vehicle of the engine driven directly with physical wrenches (no float32 observation rounding)."""

    def __init__(self, config: SimConfig, seed: int = 0, options: dict[str, Any] | None = None) -> None:
        self.engine = Engine(config, 1)
        self.engine.reset([0], [np.random.default_rng(seed)], options)
        self.nominal = self.engine.nominal

    @property
    def t(self) -> float:
        return float(self.engine.t[0])

    @property
    def x(self) -> np.ndarray:
        return self.engine.x[0]

    def observed_state(self) -> State:
        return State.from_vector(self.engine.x[0])

    def reference(self):
        return self.engine.reference(int(self.engine.k[0]))

    def step(self, u) -> None:
        self.engine.step(np.asarray(u, dtype=np.float64).reshape(1, 4), np.zeros((1, 4)))


def simulate_direct(cid, scenario, episode_s=None, controller=None, **kw):
    """Fly a registry controller in a scenario on the physics behind the env (no float32 observation
    rounding), with the scenario's nominal parameters; returns a dict of logged arrays."""
    sc = scenarios.get(scenario) if isinstance(scenario, str) else scenario
    dt = sc.ctrl_dt
    cfg = SimConfig(scenario=sc, preset=sc.preset, ctrl_dt=dt, sim_dt=sc.sim_dt,
                    episode_s=episode_s or sc.duration, randomization=sc.randomization, wind=sc.wind,
                    obs_noise=0.0)
    sim = DirectSim(cfg)
    ctrl = controller if controller is not None else baselines.make(cid, **kw)
    ctrl.reset(sim.nominal, dt)
    log = {k: [] for k in ("t", "pos", "ref", "euler", "att_ref", "u", "mem")}
    termination = ""
    for k in range(round(cfg.episode_s / dt)):
        st, r = sim.observed_state(), sim.reference()
        u = ctrl(k * dt, st, r)
        for key, val in (("t", sim.t), ("pos", st.pos), ("ref", r.pos), ("euler", st.euler),
                         ("att_ref", ctrl.diagnostics["att_ref"]), ("u", u),
                         ("mem", np.asarray(ctrl.internal_state()).reshape(-1))):
            log[key].append(np.copy(val))
        sim.step(u)
        termination = divergence(sim.x) or ""
        if termination:
            break
    out = {k: np.asarray(v) for k, v in log.items()}
    out["err"] = out["pos"] - out["ref"]
    out["termination"] = termination
    out["controller"] = ctrl
    return out
