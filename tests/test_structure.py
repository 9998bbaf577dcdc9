"""The shape of the code: stage folders, the layer contract, documentation, sizes, and
an installed package that works outside the checkout (issue 15)."""

from __future__ import annotations

import ast
import doctest
import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "roundoff"
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 60
REASON = "It is long because"


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _public_modules() -> list[Path]:
    return [
        p
        for p in _modules()
        if not any(
            part.startswith("_") and part not in ("__init__.py", "__main__.py")
            for part in p.relative_to(ROOT).parts
        )
    ]


def _public_functions(path: Path) -> list[tuple[str, ast.FunctionDef]]:
    out: list[tuple[str, ast.FunctionDef]] = []

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                visit(node.body, f"{prefix}{node.name}.")
            elif isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                decorators = {getattr(d, "id", getattr(d, "attr", "")) for d in node.decorator_list}
                if not decorators & {"property", "cached_property"}:
                    out.append((prefix + node.name, node))

    visit(ast.parse(path.read_text(encoding="utf-8")).body, "")
    return out


def _code_lines(fn: ast.FunctionDef) -> int:
    body = fn.body
    first = body[0]
    has_doc = isinstance(first, ast.Expr) and isinstance(
        getattr(first, "value", None), ast.Constant
    )
    start = (body[1].lineno if len(body) > 1 else fn.end_lineno) if has_doc else first.lineno
    assert fn.end_lineno is not None
    return fn.end_lineno - int(start or 0) + 1


def test_the_stages_are_folders():
    stages = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert len(stages) >= 4, stages
    # Nothing but the package's own entry module lives flat in roundoff/.
    assert sorted(p.name for p in PACKAGE.glob("*.py")) == ["__init__.py"]


def test_no_module_is_over_450_lines():
    sizes = {str(p.relative_to(ROOT)): len(p.read_text().splitlines()) for p in _modules()}
    assert {k: v for k, v in sizes.items() if v > MAX_MODULE_LINES} == {}


def test_no_function_is_over_60_lines_without_a_reason():
    long = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and _code_lines(node) > MAX_FUNCTION_LINES:
                if REASON not in (ast.get_docstring(node) or ""):
                    long.append(f"{path.relative_to(ROOT)}:{node.name} ({_code_lines(node)})")
    assert long == []


def test_every_public_function_has_numpydoc_parameters_and_returns():
    missing = []
    for path in _public_modules():
        for name, fn in _public_functions(path):
            doc = ast.get_docstring(fn) or ""
            args = [
                a.arg for a in fn.args.args + fn.args.kwonlyargs if a.arg not in ("self", "cls")
            ]
            returns = not (isinstance(fn.returns, ast.Constant) and fn.returns.value is None)
            where = f"{path.relative_to(ROOT)}:{name}"
            if not doc:
                missing.append(f"{where}: no docstring")
                continue
            if args and "Parameters\n----------" not in doc:
                missing.append(f"{where}: no Parameters")
            if returns and "Returns\n-------" not in doc:
                missing.append(f"{where}: no Returns")
            # Every parameter is named in its section (a group "a, b : type" counts).
            if args and "Parameters\n----------" in doc:
                section = doc.split("Parameters\n----------", 1)[1].split("\n\n")[0]
                named = {
                    n.strip().lstrip("*")
                    for line in section.splitlines()
                    if line and not line.startswith(" ")
                    for n in line.split(":")[0].split(",")
                }
                absent = [a for a in args if a not in named]
                if absent:
                    missing.append(f"{where}: parameters {absent} not documented")
    assert missing == []


def test_docstring_examples_run():
    failures = []
    for path in _modules():
        if ">>>" not in path.read_text(encoding="utf-8"):
            continue
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
        if result.failed:
            failures.append(name)
    assert failures == []


def _lint_imports(tree: Path) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("lint-imports")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run(
        [str(exe), "--no-cache", "--config", str(ROOT / "pyproject.toml")],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("module", "line", "broken"),
    [
        # A lower stage importing a higher one.
        ("core/status.py", "from roundoff.harness import run as _run  # noqa", "layers"),
        ("truth/exact.py", "from roundoff.methods import naive as _n  # noqa", "layers"),
        # Siblings of the same package importing each other in a circle.
        ("methods/registry.py", "from roundoff.methods import naive as _n  # noqa", "circles"),
    ],
)
def test_the_layer_contract_refuses_upward_imports_and_circles(tmp_path, module, line, broken):
    if not Path(sys.executable).with_name("lint-imports").exists():
        pytest.skip("import-linter is not installed")
    tree = tmp_path / "tree"
    shutil.copytree(PACKAGE, tree / "roundoff", ignore=shutil.ignore_patterns("__pycache__"))
    assert _lint_imports(tree).returncode == 0
    target = tree / "roundoff" / module
    target.write_text(target.read_text() + "\n" + line + "\n")
    out = _lint_imports(tree)
    assert out.returncode != 0
    kind = "import only from the stages below" if broken == "layers" else "No import circles"
    assert any(kind in ln and "BROKEN" in ln for ln in out.stdout.splitlines()), out.stdout


def test_an_installed_package_sweeps_outside_the_checkout(tmp_path):
    site = tmp_path / "site"
    pip = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(site),
            ".",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert pip.returncode == 0, pip.stderr
    assert (site / "roundoff" / "families" / "generic.toml").is_file()
    assert (site / "roundoff" / "families" / "multi" / "gnss.toml").is_file()
    assert (site / "roundoff" / "families" / "tracks" / "acquire.toml").is_file()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # The installed copy comes first on the path; the checkout is not on it.
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import roundoff; print(roundoff.__file__)"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert Path(where.stdout.strip()).is_relative_to(site)
    cmd = [str(site / "bin" / "roundoff"), "sweep", "--family", "generic", "--instances", "5"]
    # One compiled method and precision: the installed copy compiles its own kernels
    # (numba keys its cache by source path), and the point here is the package, not them.
    one = ["--method", "formula12", "--precision", "float64"]
    out = subprocess.run(
        [*cmd, *one, "--workers", "1", "--out", "o"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "| generic | float64 | formula12 | 5 |" in out.stdout
    assert (elsewhere / "o" / "results.parquet").is_file()


def test_the_package_list_in_pyproject_is_every_package_of_the_tree():
    import tomllib

    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    tree = {
        p.parent.relative_to(ROOT).as_posix().replace("/", ".")
        for p in (ROOT / "roundoff").rglob("__init__.py")
    }
    # The top-level cases/ folder is shipped as the data package roundoff.families.
    assert listed == tree | {
        "roundoff.families",
        "roundoff.families.multi",
        "roundoff.families.tracks",
    }


def test_the_top_level_cases_folder_is_what_roundoff_cases_lists_by_default():
    from roundoff.cases import default_cases_dir, load_families
    from roundoff.cases.multistation import load_multi_families

    assert Path(str(default_cases_dir())).resolve() == (ROOT / "cases").resolve()
    assert {f.name for f in (ROOT / "cases").glob("*.toml")} == {
        Path(f.source).name for f in load_families().values()
    }
    assert len(load_multi_families()) == len(list((ROOT / "cases" / "multi").glob("*.toml")))
    from roundoff.cases.tracks import load_track_families

    assert len(load_track_families()) == len(list((ROOT / "cases" / "tracks").glob("*.toml")))
    assert not (ROOT / "roundoff" / "cases" / "families").exists()
