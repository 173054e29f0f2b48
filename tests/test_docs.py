"""The documentation stands alone: no tracked file cites material outside the repository, and every
``docs/<page>.md#<anchor>`` reference (and every link between the docs pages) points to an existing heading."""

import pathlib
import re
import subprocess

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SELF = "tests/test_docs.py"

#: Strings that only occur in citations of files outside the repository (checked case-sensitively, except
#: the path fragments, which are checked case-insensitively).
FORBIDDEN = ("ERR" + "ATA",)  # spelled in two halves so that this file does not cite it either
FORBIDDEN_PATHS = ("shared/", "spec/", "model_ch2_ch3.md", "ch4_ch5.md", "ch6_ch7.md", "ch8_ch10.md")

#: ``docs/<page>.md#<anchor>`` anywhere in a tracked file.
DOC_REF = re.compile(r"docs/([A-Za-z0-9_\-]+\.md)#([A-Za-z0-9_\-]+)")
#: Markdown links inside the docs pages: ``](page.md#anchor)`` and ``](#anchor)``.
MD_LINK = re.compile(r"\]\(([A-Za-z0-9_\-]+\.md)?#([A-Za-z0-9_\-]+)\)")


def tracked_files():
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [p for p in out.decode().split("\0") if p]


def read_text(rel):
    try:
        return (ROOT / rel).read_text(encoding="utf-8")
    except (UnicodeDecodeError, FileNotFoundError, IsADirectoryError):
        return None  # binary (figures) or deleted in the work tree


def slug(heading):
    """GitHub's anchor of a heading: lowercase, punctuation dropped, spaces to hyphens."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(page):
    """Every anchor of a docs page (duplicate headings get GitHub's -1, -2 suffixes)."""
    seen: dict[str, int] = {}
    out = set()
    in_code = False
    for line in (DOCS / page).read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            in_code = not in_code
            continue
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m and not in_code:
            base = slug(m.group(1))
            n = seen.get(base, 0)
            out.add(base if n == 0 else f"{base}-{n}")
            seen[base] = n + 1
    return out


def test_docs_pages_exist():
    for page in ("README.md", "model.md", "controllers.md", "tasks.md", "conventions.md"):
        assert (DOCS / page).is_file(), page


def test_no_citation_of_files_outside_the_repository():
    bad = []
    for rel in tracked_files():
        if rel == SELF:
            continue
        text = read_text(rel)
        if text is None:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            hits = [w for w in FORBIDDEN if w in line]
            hits += [w for w in FORBIDDEN_PATHS if w in line.lower()]
            if hits:
                bad.append(f"{rel}:{i}: {hits}: {line.strip()[:100]}")
    assert not bad, "citations of files outside the repository:\n" + "\n".join(bad)


def test_doc_references_point_to_existing_headings():
    cache: dict[str, set[str]] = {}

    def ok(page, anchor):
        if not (DOCS / page).is_file():
            return False
        if page not in cache:
            cache[page] = anchors(page)
        return anchor in cache[page]

    bad = []
    for rel in tracked_files():
        text = read_text(rel)
        if text is None:
            continue
        for m in DOC_REF.finditer(text):
            if not ok(m.group(1), m.group(2)):
                bad.append(f"{rel}: docs/{m.group(1)}#{m.group(2)}")
        if rel.startswith("docs/") and rel.endswith(".md"):
            here = rel[len("docs/"):]
            for m in MD_LINK.finditer(text):
                page = m.group(1) or here
                if not ok(page, m.group(2)):
                    bad.append(f"{rel}: ({m.group(1) or ''}#{m.group(2)})")
    assert not bad, "references to missing headings:\n" + "\n".join(bad)


def test_slug_matches_github():
    assert slug("Dryden discretisation") == "dryden-discretisation"
    assert slug("Actuators: ideal and real") == "actuators-ideal-and-real"
    assert slug("ismc-1") == "ismc-1"


def test_the_main_job_names_files_that_exist_and_load():
    """`make run` (the README's first command) uses a shipped agent and a hyperparameter file of the repository."""
    from agents import algos
    from agents.evaluate import load_agent

    make = (ROOT / "Makefile").read_text()
    values = dict(re.findall(r"^(MAIN_[A-Z]+) := (\S+)$", make, flags=re.M))
    assert {"MAIN_PRIOR", "MAIN_SHIPPED", "MAIN_HP", "MAIN_SCALE"} <= set(values), values
    spec = load_agent(ROOT / values["MAIN_SHIPPED"])  # model.zip, vecnormalize.pkl and config.yml are there
    assert spec.config["prior"] == values["MAIN_PRIOR"]
    hp = algos.read_hyperparams("ppo", path=ROOT / values["MAIN_HP"])
    assert hp["n_envs"] >= 1
    scale = yaml.safe_load((ROOT / values["MAIN_HP"]).read_text())["QuavWindResidual-v0"]["env_kwargs"]["scale"]
    assert float(values["MAIN_SCALE"]) == pytest.approx(scale, abs=5e-4)  # the scale the search chose
