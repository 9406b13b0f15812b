"""`make report`: one self-contained page with every artifact, each with its caption.

The page is built in a temporary copy of the repository (helpers from
``test_workflow``), after a short run whose numbers are far from the paper's, so the
reference check fails: the page must still be built, and it must show why. The short run
is an experiment (its own tree, SMALL_OUT) run with strict=true, so that its check fails
the run as the reference's would.
"""

from __future__ import annotations

import base64
import json
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from conftest import (
    PY,
    REPO,
    SMALL_OUT,
    SMALL_RUN,
    TIMEOUT,
    copy_repo,
    run_child,
    run_snakemake,
    workflow_env,
)

CAPTIONS = REPO / "workflow/report"
#: Every item of the page: path -> (category, caption file).
ITEMS = {
    "results/table1.md": ("Table I", "table1.rst"),
    "figures/states.png": ("Figures", "fig_states.rst"),
    "figures/coalitions.png": ("Figures", "fig_coalitions.rst"),
    "results/check.md": ("Checks", "check.rst"),
    "results/claims.md": ("Checks", "claims.rst"),
    "results/notebooks/table1.html": ("Rendered notebooks", "notebook_table1.rst"),
    "results/notebooks/fig_states.html": ("Rendered notebooks", "notebook_fig_states.rst"),
    "results/notebooks/fig_coalitions.html": (
        "Rendered notebooks",
        "notebook_fig_coalitions.rst",
    ),
}


def _script_json(html: str, script_id: str, var: str) -> object:
    """The JSON value assigned to ``var`` in the page's ``<script id=script_id>``."""
    m = re.search(rf'<script id="{script_id}">\s*var {var} = ', html)
    assert m, f"no <script id={script_id!r}> with `var {var}` in the report"
    value, _ = json.JSONDecoder().raw_decode(html[m.end() :])
    return value


def _lead(caption_file: str) -> str:
    """The caption's bold opening words, as the page renders them."""
    m = re.match(r"\*\*(.+?)\*\*", (CAPTIONS / caption_file).read_text())
    assert m, f"{caption_file} does not open with a bold phrase"
    return m.group(1)


def test_every_caption_file_is_used_and_exists() -> None:
    sources = "\n".join(
        p.read_text() for p in [REPO / "Snakefile", *(REPO / "workflow/rules").glob("*.smk")]
    )
    named = set(re.findall(r"([\w-]+\.rst)", sources))
    present = {p.name for p in CAPTIONS.glob("*.rst")}
    assert {"workflow.rst", *(c for _, c in ITEMS.values())} <= named
    assert named <= present, f"captions named but missing: {sorted(named - present)}"
    unused = present - named
    assert not unused, f"caption files no rule uses: {sorted(unused)}"


def test_readme_links_the_report() -> None:
    readme = (REPO / "README.md").read_text()
    assert "make report" in readme and "results/report.html" in readme


@pytest.mark.slow
def test_report_holds_every_item_with_its_caption_even_when_the_check_fails(
    tmp_path: Path,
) -> None:
    if shutil.which("make") is None:
        pytest.fail("make is not installed")
    root = copy_repo(tmp_path / "repo")
    strict = [*SMALL_RUN, "strict=true"]
    run = run_snakemake(root, "-j2", *strict)
    out_dir = root / SMALL_OUT
    # A 12-step run is far from Table I: the check fails, everything else is built.
    out = (run.stdout + run.stderr)[-4000:]
    assert run.returncode != 0, "the short run was expected to fail the reference check"
    assert (out_dir / "results/check.md").is_file(), f"the check did not run:\n{out}"
    assert not (out_dir / "results/check.json").exists(), out
    assert "**FAIL**" in (out_dir / "results/check.md").read_text()

    bin_dir = Path(PY).parent
    config = " ".join(map(shlex.quote, strict[1:]))  # the run's, so the page lists it
    proc = subprocess.run(
        [
            "make",
            "--no-print-directory",
            "report",
            f"BIN={bin_dir}",
            f"READY={REPO / '.venv/.coal-ready'}",
            f"REPORT_CONFIG={config}",
            f"REPORT={SMALL_OUT}/report.html",
        ],
        cwd=root,
        env=workflow_env(root),
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    html = (out_dir / "report.html").read_text()
    assert not (root / "results").exists()  # an experiment's page stays in its tree

    results = _script_json(html, "results", "results")
    categories = _script_json(html, "categories", "categories")
    assert isinstance(results, dict) and isinstance(categories, dict)
    # the page names the experiment's files by their paths under SMALL_OUT
    results = {k.removeprefix(f"{SMALL_OUT}/"): v for k, v in results.items()}
    assert set(ITEMS) <= set(results), sorted(results)
    for path, (category, caption_file) in ITEMS.items():
        entry = results[path]
        # the page embeds the file itself, byte for byte
        data = base64.b64decode(entry["data_uri"].split("base64,", 1)[1])
        assert data == (out_dir / path).read_bytes(), path
        assert _lead(caption_file) in entry["caption"], (path, entry["caption"][:300])
        in_category = [f"{SMALL_OUT}/{path}" in files for files in categories[category].values()]
        assert any(in_category), (path, category)

    # Captions that include their file show its content on the page.
    assert "# Reference check" in results["results/check.md"]["caption"]
    assert "**FAIL**" in results["results/check.md"]["caption"]
    assert "Claims of Section V" in results["results/claims.md"]["caption"]
    assert "| Scheme |" in results["results/table1.md"]["caption"]
    snapshots = yaml.safe_load((root / "config/workflow.yaml").read_text())["n_snapshots"]
    assert f"as {snapshots} grid snapshots" in results["figures/coalitions.png"]["caption"]

    # The workflow description cites the paper and lists this run's configuration.
    desc = html[html.find('<script id="workflow-desc">') :]
    assert "10.1109/ACC.2015.7171966" in desc
    assert re.search(r"steps</tt> = <tt[^>]*>12<", desc), desc[:3000]


#: What the reference's page adds to ITEMS: the tutorial (built by the reference only).
TUTORIAL_ITEMS = {
    "results/notebooks/custom_network.html": ("Rendered notebooks", "notebook_custom_network.rst"),
    "figures/custom_network_states.png": ("Tutorial", "custom_network_figures.rst"),
    "figures/custom_network_coalitions.png": ("Tutorial", "custom_network_figures.rst"),
}
ROBUSTNESS_FIGURES = ["figures/robustness_space.png", "figures/robustness_claims.png"]


def test_make_report_on_the_committed_results_is_quiet_and_complete(tmp_path: Path) -> None:
    """`make report` as on a fresh clone: the tutorial is on the page, the robustness study
    is not (not run here), and Snakemake's per-file metadata warnings are one line."""
    page = tmp_path / "report.html"
    proc = run_child(
        ["make", "--no-print-directory", "report", f"REPORT={page}",
         f"ROBUSTNESS_RECORD={tmp_path / 'no-record'}"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=TIMEOUT,
    )  # fmt: skip
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "Missing metadata" not in out, out[-4000:]
    html = page.read_text()
    results = _script_json(html, "results", "results")
    assert isinstance(results, dict)
    for path, (_, caption_file) in {**ITEMS, **TUTORIAL_ITEMS}.items():
        entry = results[path]
        data = base64.b64decode(entry["data_uri"].split("base64,", 1)[1])
        assert data == (REPO / path).read_bytes(), path
        assert _lead(caption_file) in entry["caption"], path
    assert not set(ROBUSTNESS_FIGURES) & set(results), "the robustness study was not run here"


def test_make_report_adds_the_robustness_study_once_it_has_a_run_record() -> None:
    def targets(record: str) -> str:
        dry = run_child(
            ["make", "--no-print-directory", "-n", "report", f"ROBUSTNESS_RECORD={record}"],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60,
        )  # fmt: skip
        return dry.stdout.split(" -- ", 1)[1]

    assert targets("Makefile").split() == ["all", "robustness"]  # an existing record
    assert targets("/nonexistent").split() == ["all"]
    # the record Snakemake writes for the summary: .snakemake/metadata/<urlsafe b64 of the path>
    printed = run_child(
        ["make", "--no-print-directory", "-s", "-f", "Makefile", "-f", "-", "print-record"],
        cwd=REPO, input="print-record:\n\t@echo $(ROBUSTNESS_RECORD)\n",
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, timeout=60,
    )  # fmt: skip
    key = base64.urlsafe_b64encode(b"results/robustness/laptop/summary.md").decode()
    assert printed.stdout.strip() == f".snakemake/metadata/{key}"


def test_report_wrapper_sums_up_the_metadata_warnings(tmp_path: Path) -> None:
    fake = tmp_path / "fake.py"
    lines = [f"Missing metadata for file {p}. Maybe metadata was deleted or it was created"
             " using an older version of Snakemake. This is a non critical warning."
             for p in ("README.md", "Makefile", "results/sim/nonexistent.json")]  # fmt: skip
    fake.write_text(
        "import sys\n"
        + "".join(f"print({line!r}, file=sys.stderr)\n" for line in lines)
        + "print('Report created.', file=sys.stderr)\nsys.exit(3)\n"
    )
    proc = run_child(
        [PY, str(REPO / "workflow/scripts/report.py"), PY, str(fake)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 3  # Snakemake's status
    assert "Missing metadata" not in proc.stderr and "Report created." in proc.stderr
    assert "make report: 2 outputs were not built by a run" in proc.stderr
