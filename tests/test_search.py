"""agents.search: an Optuna search of agent hyperparameters on training seeds (docs/tasks.md#hyperparameter-search)."""

from __future__ import annotations

import pytest
import yaml

optuna = pytest.importorskip("optuna")

from agents import algos, cli  # noqa: E402
from agents import search as S  # noqa: E402

TINY_BASE = {"QuavWind-v0": {"n_timesteps": 128, "n_envs": 2, "normalize": {"norm_obs": True, "norm_reward": True},
                             "policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1,
                             "policy_kwargs": {"net_arch": [16]}}}


def _config(tmp_path, **kw):
    base_file = tmp_path / "base.yaml"
    base_file.write_text(yaml.safe_dump(TINY_BASE))
    base = dict(algo="ppo", prior="smc", level="acceleration", hyperparams_file=str(base_file), n_trials=3,
                timesteps=128, rungs=2, val_seeds=(9000, 9001), env_kwargs={"episode_s": 0.3},
                run_dir=str(tmp_path / "search"))
    return S.SearchConfig(**{**base, **kw})


def test_search_trains_reports_rungs_resumes_and_writes_a_zoo_yaml(tmp_path):
    cfg = _config(tmp_path)
    study = S.search(cfg)
    assert len(study.trials) == 3 and (tmp_path / "search" / "search.db").is_file()
    first = study.trials[0]
    # Two rungs over 128 steps of 2 envs (PPO rounds to its 64-step rollouts): validation at 64 and 128.
    assert sorted(first.intermediate_values) == [64, 128]
    assert first.user_attrs["rmse"] > 0 and 0 <= first.user_attrs["crash_rate"] <= 1
    assert set(first.params) == {p.key for p in S.SPACES["ppo"]}
    # The trial's run folder holds the trained agent.
    assert (tmp_path / "search" / "trials" / "0000" / "model.zip").is_file()
    study = S.search(_config(tmp_path, n_trials=4))
    assert len(study.trials) == 4  # resumed: one more trial, not four
    with pytest.raises(ValueError, match=r"study_name: .*other settings \(timesteps\)"):
        S.search(_config(tmp_path, timesteps=256))
    out = S.write_hyperparams(study, tmp_path / "best.yaml", command="x")
    text = out.read_text()
    assert text.startswith("# PPO hyperparameters from an Optuna search")
    hp = algos.read_hyperparams("ppo", path=out)  # a valid zoo entry
    best = study.best_trial.params
    assert hp["learning_rate"] == pytest.approx(best["learning_rate"])
    assert hp["policy_kwargs"]["log_std_init"] == pytest.approx(best["policy_kwargs.log_std_init"])
    assert hp["policy_kwargs"]["net_arch"] == [16]  # the base file's keys stay
    res = yaml.safe_load(text)["QuavWindResidual-v0"]["env_kwargs"]
    assert res == {"prior": "smc", "level": "acceleration", "scale": pytest.approx(best["residual_scale"]),
                   "prior_config": {"gains": "tuned"}}
    rows = S.trials_table(study)
    assert [r["trial"] for r in rows] == [0, 1, 2, 3]


def test_trial_args_map_params_onto_training_arguments(tmp_path):
    args = S.trial_args(_config(tmp_path), {"learning_rate": 1e-4, "policy_kwargs.log_std_init": -2.0,
                                            "residual_scale": 0.5}, tmp_path / "t")
    assert args.hyperparams == {"learning_rate": 1e-4, "policy_kwargs": {"log_std_init": -2.0}}
    assert args.residual_scale == 0.5 and args.eval_seeds == 0 and args.total_timesteps == 128
    assert args.seed == 0 and args.prior == "smc" and args.level == "acceleration"


@pytest.mark.parametrize(("kw", "match"), [
    ({"algo": "a2c"}, r"algo"),
    ({"prior": "st-smcc"}, r"prior: .*st-smc"),
    ({"level": "torque"}, r"level: must be one of"),
    ({"prior": None}, r"level: 'acceleration' needs a prior"),
    ({"prior": "gtvsmc"}, r"level: .*gtvsmc"),
    ({"n_trials": 0}, r"n_trials: must be a positive integer"),
    ({"timesteps": 1, "rungs": 2}, r"timesteps: 1 steps cannot hold 2 rungs"),
    ({"val_seeds": (10000,)}, r"val_seeds: 10000 is an evaluation seed"),
    ({"val_seeds": (1,)}, r"val_seeds: \[1\] are reset seeds of the training run"),
    ({"crash_penalty": -1.0}, r"crash_penalty: must be a finite number"),
    ({"env_kwargs": {"scenario": "default"}}, r"env_kwargs: give the scenario"),
    ({"scenario": "nope"}, r"scenario: "),
])
def test_bad_search_configs_name_the_field(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        S.check_search(_config(tmp_path, **kw))


def test_cli_search_errors_are_one_line(tmp_path, capsys):
    for argv, match in [(["search", "--val-seeds", "10000-10003"], "--val-seeds: 10000 is an evaluation seed"),
                        (["search", "--prior", "fll"], "--prior: "),
                        (["search", "--algo", "a2c"], "invalid choice"),
                        (["search", "--storage", "nope"], "--storage: 'nope' is not a database URL")]:
        with pytest.raises(SystemExit) as exc:
            cli.main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert match in err and len(err.splitlines()) == 1, err


def test_cli_search_runs_and_writes_the_yaml(tmp_path, capsys):
    base_file = tmp_path / "base.yaml"
    base_file.write_text(yaml.safe_dump(TINY_BASE))
    out = tmp_path / "best.yaml"
    code = cli.main(["search", "--algo", "ppo", "--prior", "smc", "--hyperparams-file", str(base_file),
                     "--trials", "1", "--timesteps", "64", "--rungs", "1", "--val-seeds", "9000", "--episode-s",
                     "0.3", "--out", str(tmp_path / "s"), "--write-yaml", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "trial=0 state=complete" in printed and f"-> {out}" in printed
    assert algos.read_hyperparams("ppo", path=out)["n_steps"] == 32
