"""Batched controllers: one controller over N vehicles equals N single ones.

Every registry id flies N = 3 vehicles of the default ``QuavWind-v0`` task (different seeds, three envs
stepped in lockstep, driven by the single controllers) while one batched controller with n = 3 sees the same
observations. The wrenches agree to 1e-9 at every step on every row whose episode is still running; one row
is restarted mid-run with ``reset_rows`` and compared with a freshly reset single controller from then on.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0)
from agents.policies import ControllerPolicy
from baselines.base import internal_states
from quav_gym import interface

N = 3
STEPS = 150
RESET_AT = 75  # step at which row RESET_ROW is restarted
RESET_ROW = 1
TOL = 1e-9


@pytest.fixture(scope="module")
def envs():
    out = [gym.make("QuavWind-v0") for _ in range(N)]
    yield out
    for e in out:
        e.close()


@pytest.mark.parametrize("cid", baselines.names())
def test_batched_equals_single_rollouts(cid, envs):
    policy = ControllerPolicy(cid, envs[0])  # the configuration ControllerPolicy gives the default task
    base = envs[0].unwrapped
    nominal, dt = base.nominal, float(base.dt)
    proto = policy._proto
    batch = copy.deepcopy(proto)
    batch.reset(nominal, dt, N)
    singles = [copy.deepcopy(proto) for _ in range(N)]
    for c in singles:
        c.reset(nominal, dt)
    obs = [e.reset(seed=100 + i)[0] for i, e in enumerate(envs)]
    alive = np.ones(N, dtype=bool)
    steps = np.zeros(N, dtype=np.int64)  # control steps since each row's (controller) start
    compared = 0
    with np.errstate(all="ignore"):  # a terminated row may carry a diverged state; it is no longer compared
        for k in range(STEPS):
            if k == RESET_AT:
                batch.reset_rows(np.array([RESET_ROW]))
                singles[RESET_ROW] = copy.deepcopy(proto)
                singles[RESET_ROW].reset(nominal, dt)
                steps[RESET_ROW] = 0
            o = interface.decode_obs(np.stack(obs))
            u_b = batch(steps * dt, o.state, o.ref)
            assert u_b.shape == (N, 4)
            for i in np.flatnonzero(alive):
                oi = interface.decode_obs(obs[i])
                u_i = singles[i](float(steps[i] * dt), oi.state, oi.ref)
                np.testing.assert_allclose(u_b[i], u_i, rtol=TOL, atol=TOL, err_msg=f"{cid} row {i} step {k}")
                compared += 1
                a = np.clip(interface.wrench_to_action(u_i, nominal), -1.0, 1.0).astype(np.float32)
                obs[i], _, terminated, truncated, _ = envs[i].step(a)
                alive[i] = not (terminated or truncated)
            steps += 1
            if not alive.any():
                break
    assert compared >= N * RESET_AT  # the rows flew at least until the row reset
    mem = internal_states(batch)
    assert mem.ndim == 2 and mem.shape[0] == N
    for i in np.flatnonzero(alive):
        np.testing.assert_allclose(mem[i], internal_states(singles[i])[0], rtol=TOL, atol=TOL)
    for key, val in batch.diagnostics.items():
        assert np.shape(val)[:1] == (N,), f"{cid}: diagnostics[{key!r}] has shape {np.shape(val)}"


@pytest.mark.parametrize("cid", baselines.names())
def test_reset_rows_forms_and_single_mode(cid, envs):
    """reset_rows accepts a bool mask or indices; a batch of one equals single mode; n mismatch is refused."""
    base = envs[0].unwrapped
    nominal, dt = base.nominal, float(base.dt)
    proto = ControllerPolicy(cid, envs[0])._proto
    obs = envs[0].reset(seed=7)[0]
    single, one = copy.deepcopy(proto), copy.deepcopy(proto)
    single.reset(nominal, dt)
    one.reset(nominal, dt, 1)
    a, b = copy.deepcopy(proto), copy.deepcopy(proto)
    a.reset(nominal, dt, N)
    b.reset(nominal, dt, N)
    o1 = interface.decode_obs(obs)
    ob = interface.decode_obs(np.stack([obs] * N))
    o_one = interface.decode_obs(obs[None])
    for k in range(5):
        np.testing.assert_allclose(one(k * dt, o_one.state, o_one.ref)[0], single(k * dt, o1.state, o1.ref),
                                   rtol=TOL, atol=TOL)
        a(k * dt, ob.state, ob.ref)
        b(k * dt, ob.state, ob.ref)
    a.reset_rows(np.array([False, True, True]))
    b.reset_rows([1, 2])
    np.testing.assert_array_equal(internal_states(a), internal_states(b))
    fresh = copy.deepcopy(proto)
    fresh.reset(nominal, dt)
    t = np.array([5 * dt, 0.0, 0.0])
    ua, ub, uf = a(t, ob.state, ob.ref), b(t, ob.state, ob.ref), fresh(0.0, o1.state, o1.ref)
    np.testing.assert_array_equal(ua, ub)
    np.testing.assert_allclose(ua[1:], np.stack([uf, uf]), rtol=TOL, atol=TOL)
    with pytest.raises(ValueError):
        a(0.0, o1.state, o1.ref)  # a single state for a batch of 3


@pytest.mark.parametrize("action_mode", ["wrench", "rotor_speeds"])
@pytest.mark.parametrize("preset", ["realistic", "book"])
@pytest.mark.parametrize("cid", ["st-smc", "smc"])
def test_policy_batch_equals_single_policies(cid, preset, action_mode):
    """ControllerPolicy on a batch of 3 observations (one controller, per-row clocks and episode starts)
    gives the actions of three single-env policies, in both action modes."""
    envs = [gym.make("QuavWind-v0", preset=preset, action_mode=action_mode) for _ in range(N)]
    batched = ControllerPolicy(cid, envs[0])
    singles = [ControllerPolicy(cid, e) for e in envs]
    obs = [e.reset(seed=20 + i)[0] for i, e in enumerate(envs)]
    starts = np.ones(N, dtype=bool)
    for k in range(30):
        if k == 12:
            starts[2] = True  # row 2 restarts its episode (same env state: only the controller restarts)
        a_b, _ = batched.predict(np.stack(obs), episode_start=starts)
        assert a_b.shape == (N, 4) and a_b.dtype == np.float32
        for i in range(N):
            a_i, _ = singles[i].predict(obs[i], episode_start=np.array([starts[i]]))
            np.testing.assert_allclose(a_b[i], a_i, rtol=0, atol=1e-6)
            obs[i] = envs[i].step(a_i)[0]
        starts[:] = False
    mem = batched.internal_state()
    assert mem.shape[0] == N
    np.testing.assert_allclose(mem[1], singles[1].controller.internal_state(), rtol=TOL, atol=TOL)
    assert len(batched.diagnostics) == N and set(batched.diagnostics[0]) == set(singles[0].diagnostics[0])
    batched.predict(np.stack(obs[:2]))  # a new batch size rebuilds the controller with n = 2
    assert batched.internal_state().shape[0] == 2
    for e in envs:
        e.close()


@pytest.mark.parametrize("cid", baselines.names())
def test_shadow_calls_equal_a_deep_copys_and_leave_the_policy_as_it_was(cid, envs):
    # The residual's zero-residual preview runs on ControllerPolicy.shadow() instead of a deep copy: it must
    # act as the deep copy does, bit for bit, through a row restart, and never touch the policy it came from.
    policy = ControllerPolicy(cid, envs[0])
    obs = np.stack([e.reset(seed=40 + i)[0] for i, e in enumerate(envs)])
    start = np.ones(N, dtype=bool)
    for _ in range(20):
        action, _ = policy.predict(obs, episode_start=start)
        obs = np.stack([e.step(a)[0] for e, a in zip(envs, action, strict=True)])
        start = np.zeros(N, dtype=bool)
    before = internal_states(policy.batch_controller).copy()
    untouched, deep, shadow = copy.deepcopy(policy), copy.deepcopy(policy), policy.shadow()
    restart = np.array([False, True, False])
    for k in range(3):
        a, _ = deep.predict(obs, episode_start=restart if k == 1 else start)
        b, _ = shadow.predict(obs, episode_start=restart if k == 1 else start)
        assert np.array_equal(a, b)
        assert np.array_equal(internal_states(deep.batch_controller), internal_states(shadow.batch_controller))
        da, db = deep.batch_controller.diagnostics, shadow.batch_controller.diagnostics
        assert da.keys() == db.keys() and all(np.array_equal(da[k], db[k]) for k in da)
    assert np.array_equal(internal_states(policy.batch_controller), before)
    after, _ = policy.predict(obs, episode_start=start)  # and it acts as a copy taken before the shadow's calls
    first, _ = untouched.predict(obs, episode_start=start)
    assert np.array_equal(after, first)
    assert np.array_equal(internal_states(policy.batch_controller), internal_states(untouched.batch_controller))
