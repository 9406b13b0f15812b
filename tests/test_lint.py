"""The hosted CI workflow and CITATION.cff: valid, least-privilege, pinned, consistent.

``make lint`` validates both offline; these tests also check that each validator
rejects a broken copy, so a validator that checks nothing cannot pass them.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CI = REPO / ".github/workflows/ci.yml"
CFF = REPO / "CITATION.cff"
PINNED = re.compile(r"^\s*(?:-\s+)?uses:\s+([\w.-]+/[\w./-]+)@([0-9a-f]{40}) # v\d+\.\d+\.\d+\s*$")


def _tool(name: str, *args: str | Path, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / name), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def _steps() -> list[dict[str, object]]:
    jobs = yaml.safe_load(CI.read_text())["jobs"]
    return [step for job in jobs.values() for step in job["steps"]]


# ---------------------------------------------------------------- CITATION.cff


def test_citation_cff_is_valid_and_a_broken_one_is_not(tmp_path: Path) -> None:
    ok = _tool("check-jsonschema", "--builtin-schema", "vendor.citation-file-format", CFF)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    broken = tmp_path / "CITATION.cff"
    broken.write_text(CFF.read_text().replace("type: conference-paper", "type: talk-at-a-bar"))
    bad = _tool("check-jsonschema", "--builtin-schema", "vendor.citation-file-format", broken)
    assert bad.returncode == 1 and "talk-at-a-bar" in bad.stdout + bad.stderr


def test_citation_cites_the_software_and_references_the_paper() -> None:
    cff = yaml.safe_load(CFF.read_text())
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert cff["cff-version"] == "1.2.0"
    assert cff["type"] == "software"
    assert cff["version"] == project["version"]
    assert cff["license"] == "MIT" == project["license"]["text"]
    # The software cites itself; the paper is referenced, not substituted for it.
    assert "preferred-citation" not in cff
    papers = [r for r in cff["references"] if r.get("doi") == "10.1109/ACC.2015.7171966"]
    assert len(papers) == 1
    paper = papers[0]
    assert paper["type"] == "conference-paper"
    assert paper["title"] == "Coalitional control: a bottom-up approach"
    assert [a["family-names"] for a in paper["authors"]] == ["Fele", "Maestre", "Camacho"]
    assert paper["year"] == 2015
    assert paper["conference"]["name"] == "2015 American Control Conference (ACC)"
    assert paper["conference"]["city"] == "Chicago"
    # The README cites the same paper.
    assert "10.1109/ACC.2015.7171966" in (REPO / "README.md").read_text()


# ---------------------------------------------------------------- .github/workflows/ci.yml


def test_ci_workflow_matches_the_github_schema_and_a_broken_one_does_not(tmp_path: Path) -> None:
    ok = _tool("check-jsonschema", "--builtin-schema", "vendor.github-workflows", CI)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    broken = tmp_path / "ci.yml"
    broken.write_text(CI.read_text().replace("contents: read", "contents: everything"))
    bad = _tool("check-jsonschema", "--builtin-schema", "vendor.github-workflows", broken)
    assert bad.returncode == 1, bad.stdout


def test_zizmor_finds_nothing_offline_and_flags_an_unpinned_copy(tmp_path: Path) -> None:
    ok = _tool("zizmor", "--offline", ".github/workflows/")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    copy = tmp_path / ".github/workflows"
    copy.mkdir(parents=True)
    text = re.sub(r"(actions/checkout)@[0-9a-f]{40} # (v\d+)\S*", r"\1@\2", CI.read_text())
    (copy / "ci.yml").write_text(text.replace("persist-credentials: false", "fetch-depth: 1"))
    bad = _tool("zizmor", "--offline", copy)
    out = bad.stdout + bad.stderr
    assert bad.returncode != 0 and "unpinned-uses" in out and "artipacked" in out, out


def test_ci_workflow_is_least_privilege_pinned_and_runs_the_suite() -> None:
    text = CI.read_text()
    doc = yaml.safe_load(text)
    # PyYAML reads the key `on` as True.
    triggers = doc.get("on", doc.get(True))
    assert set(triggers) == {"push", "pull_request"}
    assert doc["permissions"] == {"contents": "read"}
    for job in doc["jobs"].values():
        assert set(job.get("permissions", {"contents": "read"}).values()) <= {"read", "none"}

    uses = [line for line in text.splitlines() if re.match(r"^\s*(-\s+)?uses:", line)]
    assert uses and all(PINNED.match(line) for line in uses), uses
    steps = _steps()
    checkout = [s for s in steps if str(s.get("uses", "")).startswith("actions/checkout@")]
    assert checkout and all(s["with"]["persist-credentials"] is False for s in checkout)
    pythons = [s for s in steps if str(s.get("uses", "")).startswith("actions/setup-python@")]
    assert len(pythons) == len(doc["jobs"])
    for python in pythons:
        assert python["with"]["python-version"] == "3.11"
        assert python["with"]["cache"] == "pip"
        assert "environment.lock" in python["with"]["cache-dependency-path"].split()
    assert all(j["runs-on"].startswith("ubuntu") for j in doc["jobs"].values())

    runs = [str(s.get("run", "")) for s in steps]
    assert any(re.search(r"\bmake test\b(?!-)", r) for r in runs)
    assert any(re.search(r"^sudo .*\bmake test-slurm\b", r) for r in runs)
    (upload,) = [s for s in steps if str(s.get("uses", "")).startswith("actions/upload-artifact@")]
    paths = upload["with"]["path"].split()
    assert {"results/notebooks/*.html", "results/check.md"} <= set(paths)
    assert upload["with"]["if-no-files-found"] == "error"


def test_every_make_target_the_ci_runs_exists() -> None:
    make = (REPO / "Makefile").read_text()
    targets = set(re.findall(r"^([a-z][\w-]*):", make, re.M))
    called = {
        t for s in _steps() for t in re.findall(r"\bmake ([a-z][\w-]*)", str(s.get("run", "")))
    }
    missing = called - targets
    assert not missing, f"ci.yml runs make targets the Makefile lacks: {sorted(missing)}"


# ---------------------------------------------------------------- make lint


@pytest.mark.slow
def test_make_lint_passes() -> None:
    if shutil.which("make") is None:
        pytest.fail("make is not installed")
    proc = subprocess.run(
        ["make", "--no-print-directory", "lint"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-6000:]
