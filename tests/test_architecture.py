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


# ----------------------------------------------------------------------------------- layers inside agents/

#: The modules of agents/, bottom to top (agents/__init__.py lists them; each docstring says what it holds). A
#: module may import only modules before it; ``tune`` (Optuna studies of controller gains) sits between evaluate and
#: train.
AGENTS_LAYERS = [
    "__init__",
    "seeds",
    "stats",
    "runio",
    "policies",
    "residual",
    "vec",
    "history",
    "asymmetric",
    "ars_policy",
    "checkpoint",
    "envs",
    "algos",
    "callbacks",
    "rollout",
    "evaluate",
    "tune",
    "train",
    "search",
    "ars",
    "report",
    "sweep",
    "bench",
    "cli",
    "__main__",
]
#: Optional heavy dependencies: the only imports allowed inside a function.
HEAVY = {"torch", "stable_baselines3", "sb3_contrib", "optuna", "ray", "matplotlib", "rl_zoo3", "tensorboard"}
#: Entry points that may import agents.cli (nothing inside the library may).
CLI_ENTRY_POINTS = {"__main__"}


def _agents_modules():
    return {p.stem: p for p in sorted((ROOT / "agents").glob("*.py"))}


def _intra_imports(path):
    """(target module, at module level?, line) of every import of another agents module in ``path``."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for node in top_level_if_bodies(tree):
        top.add(id(node))
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            targets = [f"agents.{a.name}" for a in node.names] if node.module == "agents" else [node.module]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(f"{path}: relative import at line {node.lineno}; write agents.<module>")
        for t in targets:
            parts = t.split(".")
            if parts[0] == "agents" and len(parts) > 1:
                yield parts[1], id(node) in top, node.lineno


def top_level_if_bodies(tree):
    """Statements of module-level ``if`` blocks (``if TYPE_CHECKING:`` / ``if __name__ == ...``) count as top level."""
    for n in tree.body:
        if isinstance(n, ast.If):
            yield from n.body
            yield from n.orelse


def _module_level_heavy(path):
    """Whether ``path`` imports a heavy dependency at module level (then importing it is importing that one)."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module] if isinstance(node, ast.ImportFrom) and node.module else []
        if any(n.split(".")[0] in HEAVY for n in names):
            return True
    return False


def _heavy_modules():
    """agents modules that pull in a heavy dependency when imported (directly or through another agents module)."""
    mods = _agents_modules()
    heavy = {m for m, p in mods.items() if _module_level_heavy(p)}
    changed = True
    while changed:
        changed = False
        for m, p in mods.items():
            if m not in heavy and any(top and t in heavy for t, top, _ in _intra_imports(p)):
                heavy.add(m)
                changed = True
    return heavy


def test_every_agents_module_has_a_layer():
    unknown = sorted(set(_agents_modules()) - set(AGENTS_LAYERS))
    assert not unknown, f"agents modules missing from AGENTS_LAYERS (add them at their layer): {unknown}"
    assert len(set(AGENTS_LAYERS)) == len(AGENTS_LAYERS)


@pytest.mark.parametrize("name", sorted(_agents_modules()), ids=str)
def test_agents_imports_point_down(name):
    path = _agents_modules()[name]
    rank = {m: i for i, m in enumerate(AGENTS_LAYERS)}
    for target, _, line in _intra_imports(path):
        assert target in rank, f"agents/{name}.py:{line} imports agents.{target}, which has no layer"
        assert rank[target] < rank[name], (f"agents/{name}.py:{line} imports agents.{target}, which is not below it "
                                           f"in AGENTS_LAYERS")


@pytest.mark.parametrize("name", sorted(_agents_modules()), ids=str)
def test_function_level_imports_only_for_heavy_dependencies(name):
    """Inside a function: only torch/SB3/ray/... or an agents module that imports one at module level."""
    path = _agents_modules()[name]
    heavy = _heavy_modules()
    for target, top, line in _intra_imports(path):
        assert top or target in heavy, (f"agents/{name}.py:{line} imports agents.{target} inside a function; "
                                        "import it at module level (it is below) or restructure")


def test_nothing_imports_the_cli():
    for name, path in _agents_modules().items():
        if name in CLI_ENTRY_POINTS or name == "cli":
            continue
        assert "cli" not in {t for t, _, _ in _intra_imports(path)}, f"agents/{name}.py imports agents.cli"
    for pkg in ("quav_gym", "baselines"):
        for path in files(pkg):
            assert not any(m.startswith("agents") for m in imports(path)), f"{path} imports agents"


def _find_cycle(graph):
    """One import cycle of ``graph`` (module -> imported modules) as a list of modules, or None."""
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt in graph and state.get(nxt) is None:
                found = visit(nxt, [*stack, nxt])
                if found:
                    return found
        state[node] = 2
        return None

    for name in sorted(graph):
        if state.get(name) is None:
            found = visit(name, [name])
            if found:
                return found
    return None


def _import_graph(paths):
    return {p.stem: {t for t, _, _ in _intra_imports(p)} for p in paths}


def test_agents_has_no_import_cycles():
    """Every intra-agents import (module or function level) as an edge: the graph must be acyclic."""
    cycle = _find_cycle(_import_graph(_agents_modules().values()))
    assert cycle is None, "import cycle: " + " -> ".join(f"agents.{m}" for m in cycle)


def test_the_checks_see_a_function_level_cycle(tmp_path):
    """The checks themselves on two modules that import each other, one of them inside a function."""
    (tmp_path / "stats.py").write_text("def f():\n    from agents.evaluate import evaluate\n    return evaluate\n")
    (tmp_path / "evaluate.py").write_text("from agents import stats\n")
    assert list(_intra_imports(tmp_path / "stats.py")) == [("evaluate", False, 2)]
    assert _find_cycle(_import_graph(sorted(tmp_path.glob("*.py")))) == ["evaluate", "stats", "evaluate"]
