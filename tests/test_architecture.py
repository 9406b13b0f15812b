"""The package's shape: the core never imports the study, and library modules stay libraries."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

import coal
from coal.study.tables import REFERENCES_PATH

SRC = Path(coal.__file__).resolve().parent
NOTEBOOKS = sorted((SRC.parents[1] / "notebooks").glob("*.ipynb"))
CORE = sorted(p for p in SRC.glob("*.py") if p.name != "__init__.py")
STUDY = sorted((SRC / "study").rglob("*.py"))
#: Modules that are command lines, not libraries.
ENTRY_POINTS = {
    SRC / "cli.py",
    SRC / "study" / "cli.py",
    SRC / "study" / "robustness" / "commands.py",
    SRC / "study" / "identification" / "cli.py",  # the census's chunk jobs (its rules)
}


def _imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (lazy imports and TYPE_CHECKING included)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def test_the_core_exists_where_the_docs_say() -> None:
    names = {p.stem for p in CORE}
    expected = {"network", "mpc", "qp", "polish", "bank", "coalitions", "bargaining"}
    assert {*expected, "controller", "simulate", "results", "scheme", "config"} <= names


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.name)
def test_core_never_imports_the_study(path: Path) -> None:
    bad = sorted(n for n in _imports(path) if n == "coal.study" or n.startswith("coal.study."))
    assert not bad, f"{path.name} imports {bad}"


def _runtime_imports(path: Path) -> set[str]:
    """Top-level packages imported outside ``if TYPE_CHECKING:`` blocks."""
    found: set[str] = set()
    todo: list[ast.AST] = [ast.parse(path.read_text(), str(path))]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo += node.orelse
            continue
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
        todo += list(ast.iter_child_nodes(node))
    return found


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.name)
def test_only_the_qp_module_touches_cvxpy(path: Path) -> None:
    if path.name == "qp.py":
        assert "cvxpy" in _runtime_imports(path)
    else:
        assert "cvxpy" not in _runtime_imports(path), f"{path.name} imports cvxpy"


@pytest.mark.parametrize("path", [*CORE, *STUDY], ids=lambda p: f"{p.parent.name}/{p.name}")
def test_library_modules_hold_no_argparse_entry_point(path: Path) -> None:
    if path in ENTRY_POINTS:
        pytest.skip("a command-line module")
    assert "argparse" not in _imports(path), f"{path.name} builds a command line"
    assert "__main__" not in path.read_text(), f"{path.name} is runnable as a script"


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.name)
def test_no_core_module_imports_matplotlib(path: Path) -> None:
    assert "matplotlib" not in {n.split(".")[0] for n in _imports(path)}, path.name


def test_matplotlib_is_a_dependency_of_the_study_only() -> None:
    project = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["project"]

    def names(reqs: list[str]) -> set[str]:
        return {re.split(r"[\s<>=!~\[;]", r, maxsplit=1)[0].lower() for r in reqs}

    assert "matplotlib" not in names(project["dependencies"])
    assert "matplotlib" in names(project["optional-dependencies"]["study"])
    assert "numpy" in names(project["dependencies"])  # the parse sees a core dependency


def test_importing_coal_loads_neither_the_study_nor_cvxpy_nor_pyplot() -> None:
    code = (
        "import sys, coal\n"
        "bad = [m for m in sys.modules if m.startswith(('coal.study', 'cvxpy', "
        "'matplotlib.pyplot'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_default_simulation_loads_neither_cvxpy_nor_scipy_stats() -> None:
    """The direct QP builder is the default: cvxpy (1.5 s, 1.1 s of it scipy.stats) never loads."""
    code = (
        "import sys, coal\n"
        "r = coal.simulate(coal.load_config(overrides={'steps': 3}), 'coo', 'b')\n"
        "assert r.solver['qp_solves'] > 0\n"
        "bad = [m for m in sys.modules if m.startswith(('cvxpy', 'scipy.stats'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    # and the check sees them when they do load: the cvxpy backend pulls both in
    loaded = subprocess.run(
        [sys.executable, "-c", code.replace("'steps': 3", "'steps': 3, 'qp_backend': 'cvxpy'")],
        capture_output=True,
        text=True,
    )
    assert loaded.returncode != 0 and "cvxpy" in loaded.stderr


def test_importing_figures_does_not_choose_a_backend() -> None:
    code = (
        "import matplotlib\n"
        "matplotlib.use('svg')\n"
        "import coal.study.figures\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _numbers(code: str) -> set[float]:
    return {
        float(n.value)
        for n in ast.walk(ast.parse(code))
        if isinstance(n, ast.Constant) and isinstance(n.value, int | float)
        and not isinstance(n.value, bool)
    }  # fmt: skip


def _paper_numbers() -> set[float]:
    refs = yaml.safe_load((SRC / "study" / "references.yaml").read_text())["table1"]
    paper = {float(entry["value"]) for entry in refs.values()}
    assert len(paper) == 4
    return paper


def _notebook_code(path: Path) -> str:
    cells = json.loads(path.read_text())["cells"]
    return "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")


def test_the_papers_numbers_live_only_in_references_yaml() -> None:
    paper = _paper_numbers()
    for path in [*CORE, *STUDY]:
        assert not (_numbers(path.read_text()) & paper), f"{path.name} writes a Table I value"
    assert NOTEBOOKS, "no notebooks found"
    for path in NOTEBOOKS:
        code = _notebook_code(path)
        assert not (_numbers(code) & paper), f"{path.name} writes a Table I value"
    # the check sees one: the calibration notebook's earlier `cen0 / 1.40e4 - 1`
    assert _numbers("err = cen0 / 1.40e4 - 1") & paper


def test_the_repositorys_references_yaml_is_the_packaged_one() -> None:
    root = SRC.parents[1] / "references.yaml"
    if not root.exists():
        pytest.skip("not a source checkout")
    assert root.resolve() == REFERENCES_PATH.resolve()


#: Library modules that still locate the repository (owned elsewhere; see issue 15, item 7).
def _locates_repository(text: str) -> bool:
    """Whether code climbs from ``__file__`` (``Path(__file__)...parents``) or imports a root."""
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Attribute) and node.attr in ("parents", "parent"):
            if "__file__" in ast.unparse(node.value):
                return True
        if isinstance(node, ast.ImportFrom) and any(a.name == "REPO_ROOT" for a in node.names):
            return True
    return False


@pytest.mark.parametrize("path", [*CORE, *STUDY], ids=lambda p: f"{p.parent.name}/{p.name}")
def test_library_modules_never_locate_the_repository(path: Path) -> None:
    assert not _locates_repository(path.read_text()), f"{path.name} climbs from __file__"


def test_the_repository_check_sees_a_climb() -> None:
    assert _locates_repository('ROOT = Path(__file__).resolve().parents[3] / "x.yaml"')
    assert _locates_repository("HERE = Path(__file__).parent")
    assert _locates_repository("from coal.study.experiment import REPO_ROOT")
    assert not _locates_repository('PATH = Path(str(resources.files("coal") / "x.yaml"))')


_DATA_READS = (
    "import sys\n"
    "opened = []\n"
    "def hook(event, args):\n"
    "    if event == 'open' and isinstance(args[0], str) and "
    "args[0].endswith(('.yaml', '.yml', '.json', '.csv')) and '.dist-info' not in args[0]:\n"
    "        opened.append(args[0])\n"
    "sys.addaudithook(hook)\n"
    "import {module}\n"
    "print(repr(opened))\n"
)


def _data_files_read_by_import(module: str) -> list[str]:
    out = subprocess.run(
        [sys.executable, "-c", _DATA_READS.format(module=module)],
        check=True,
        capture_output=True,
        text=True,
    )
    reads: list[str] = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    return reads


def test_importing_the_calibration_reads_no_file() -> None:
    assert _data_files_read_by_import("coal.study.calibration") == []
    # the check sees a read at import: the claims derive their tolerances from Table I
    assert any(
        p.endswith("references.yaml") for p in _data_files_read_by_import("coal.study.claims")
    )


def test_the_public_api_is_exported_from_coal() -> None:
    for name in (
        "simulate", "load_config", "FlowNetwork", "grid_network", "load_network",
        "CoalitionalController", "SimulationResult", "SolverError", "Coalition",
        "BargainingEvent", "PlayerMPC", "Scheme",
    ):  # fmt: skip
        assert name in coal.__all__ and hasattr(coal, name), name


def test_simulate_given_a_dict_says_to_call_load_config() -> None:
    with pytest.raises(TypeError, match="load_config"):
        coal.simulate({"horizon": 12}, "cen")  # type: ignore[arg-type]


TESTS = sorted(Path(__file__).resolve().parent.rglob("*.py"))


@pytest.mark.parametrize("path", TESTS, ids=lambda p: str(p.relative_to(p.parents[1])))
def test_no_test_module_imports_another(path: Path) -> None:
    # shared helpers live in conftest.py: a test that imports another test module only
    # collects when that module's folder happens to be on sys.path
    assert not {n for n in _imports(path) if n.split(".")[0].startswith("test_")}, path


def test_the_test_import_check_sees_one(tmp_path: Path) -> None:
    probe = tmp_path / "test_probe.py"
    probe.write_text("def f():\n    from test_workflow import PY\n")
    assert "test_workflow" in _imports(probe)
