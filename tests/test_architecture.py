"""Meta-tests of the project's conventions: import direction (docs/conventions.md#dependency-rules), no legacy RNG."""

import ast
import inspect
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PURE = {"params", "rotation", "dynamics", "motors", "aero", "wind", "disturbances", "randomize", "reference",
        "scenarios", "interface", "reward", "metrics", "engine"}
BASELINES_MAY_IMPORT = {"quav_gym.params", "quav_gym.rotation", "quav_gym.reference", "quav_gym.dynamics",
                        "quav_gym.motors"}


def imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def files(pkg):
    return sorted((ROOT / pkg).rglob("*.py"))


@pytest.mark.parametrize("path", files("quav_gym"), ids=lambda p: str(p.relative_to(ROOT)))
def test_quav_gym_never_imports_baselines_agents_or_torch(path):
    for mod in imports(path):
        top = mod.split(".")[0]
        assert top not in ("baselines", "agents", "torch", "stable_baselines3"), f"{path} imports {mod}"
        if path.stem != "render":
            assert top != "matplotlib" or _is_lazy(path, mod), f"{path} imports matplotlib at module level"
    if path.parent.name in PURE or path.stem in PURE:
        assert not any(m.split(".")[0] == "gymnasium" for m in imports(path)), f"{path} is pure but imports gymnasium"


def _is_lazy(path, mod):
    tree = ast.parse(path.read_text())
    return all(not (isinstance(n, (ast.Import, ast.ImportFrom)) and mod in ast.unparse(n)) for n in tree.body)


@pytest.mark.parametrize("path", files("baselines"), ids=lambda p: str(p.relative_to(ROOT)))
def test_baselines_import_only_numpy_and_allowed_quav_gym(path):
    for mod in imports(path):
        top = mod.split(".")[0]
        if top == "quav_gym":
            assert mod in BASELINES_MAY_IMPORT, f"{path} imports {mod}"
        assert top not in ("gymnasium", "scipy", "torch", "stable_baselines3", "agents"), f"{path} imports {mod}"


@pytest.mark.parametrize("path", [*files("quav_gym"), *files("baselines"), *files("agents")],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_global_numpy_random(path):
    src = path.read_text()
    for bad in ("np.random.seed", "np.random.rand(", "np.random.randn", "np.random.uniform", "np.random.normal",
                "np.random.choice", "np.random.randint"):
        assert bad not in src, f"{path} uses the global RNG ({bad})"


def test_env_has_no_var_kwargs():
    from quav_gym.env import QuavWindEnv

    sig = inspect.signature(QuavWindEnv.__init__)
    assert all(p.kind is not inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values())
