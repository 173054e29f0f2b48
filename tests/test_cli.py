"""The command line's structure: one definition per option, argparse only in agents.cli, progress and TensorBoard."""

import ast
import collections
import json
import pathlib
import subprocess
import sys

import pytest

from agents import cli
from agents.runio import progress_enabled

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _add_argument_flags(path):
    """Every option string passed to an ``add_argument`` call in ``path``."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "add_argument":
            for a in node.args:
                if isinstance(a, ast.Constant) and isinstance(a.value, str) and a.value.startswith("-"):
                    yield a.value


def test_every_option_is_defined_once():
    counts = collections.Counter(_add_argument_flags(ROOT / "agents" / "cli.py"))
    twice = {f: n for f, n in counts.items() if n > 1}
    assert not twice, f"options defined more than once in agents/cli.py (write an _add_* helper): {twice}"


@pytest.mark.parametrize("path", sorted((ROOT / "agents").glob("*.py")), ids=lambda p: p.name)
def test_argparse_lives_in_cli_only(path):
    if path.name == "cli.py":
        return
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            assert "argparse" not in names, f"{path.name}:{node.lineno} imports argparse"
        if isinstance(node, ast.Attribute):
            assert node.attr not in ("add_argument", "add_parser", "parse_args"), \
                f"{path.name}:{node.lineno} defines command-line options"


def test_shared_options_reach_every_subcommand():
    p = cli.build_parser("quav")
    for argv in (["eval", "--policies", "st-smc"], ["sweep", "--policies", "st-smc"]):
        ns = p.parse_args([*argv, "--scenario", "hover", "--episode-s", "2", "--jobs", "2", "--batch-size", "3",
                           "--backend", "ray", "--ray-address", "h:1", "--n-boot", "5", "--boot-seed", "1",
                           "--no-progress", "--seeds", "10000-10002"])
        assert (ns.scenario, ns.episode_s, ns.jobs, ns.batch_size, ns.backend, ns.ray_address, ns.n_boot,
                ns.boot_seed, ns.progress, ns.seeds) == ("hover", 2.0, 2, 3, "ray", "h:1", 5, 1, False,
                                                         [10000, 10001, 10002])
    assert p.parse_args(["sweep", "--policies", "x"]).seeds == 5
    assert p.parse_args(["eval", "--policies", "x"]).seeds == 10
    ns = p.parse_args(["train", "--seeds", "0-4", "--backend", "ray", "--tensorboard", "--quiet"])
    assert (ns.seeds, ns.backend, ns.tensorboard, ns.progress) == ([0, 1, 2, 3, 4], "ray", True, False)


def test_progress_only_on_a_terminal_outside_ci(monkeypatch):
    class Tty:
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stderr", Tty())
    monkeypatch.delenv("CI", raising=False)
    assert progress_enabled(True) and not progress_enabled(False)
    monkeypatch.setenv("CI", "true")
    assert not progress_enabled(True)
    monkeypatch.delenv("CI")
    monkeypatch.setattr(sys, "stderr", object())  # no isatty: a pipe or a file
    assert not progress_enabled(True)


def test_python_m_agents_is_the_cli():
    proc = subprocess.run([sys.executable, "-m", "agents", "scenarios"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=True)
    assert "default" in proc.stdout and "hover" in proc.stdout


def test_tune_command_runs_a_study(tmp_path, capsys):
    pytest.importorskip("optuna")
    out = tmp_path / "tune"
    assert cli.main(["tune", "--controller", "fl", "--trials", "2", "--seeds", "0-1", "--max-steps", "20",
                     "--out", str(out)]) == 0
    assert "fl: 2 trials, best" in capsys.readouterr().out
    assert (out / "tune.db").exists()


def test_train_tensorboard_writes_under_the_run_folder(tmp_path, capsys):
    pytest.importorskip("tensorboard")
    out = tmp_path / "run"
    assert cli.main(["train", "--algo", "ppo", "--timesteps", "64", "--n-envs", "2", "--episode-s", "0.2",
                     "--hyperparams-json", json.dumps({"n_steps": 32, "batch_size": 32, "n_epochs": 1}),
                     "--eval-seeds", "0", "--out", str(out), "--tensorboard", "--no-progress"]) == 0
    events = list((out / "tb").rglob("events.out.tfevents.*"))
    assert events and events[0].parent.name == "ppo-scratch-seed0_1"
    assert "tb/" in capsys.readouterr().out
