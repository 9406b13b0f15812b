"""The README as the front page and the Sphinx user guide in docs/.

* The docs build with ``-W`` (any warning fails), the guide's pages and the tutorial included.
* The README is at most 150 lines, with a table of contents that matches its headings.
* Every relative link and every repository path that the README and the guide name exists
  (or is one that git ignores: a generated output, a venv).
* The README's custom-network snippet runs; its robustness verdict is the committed summary's.
* The generated blocks (Table I in the README, the robustness summary in the guide) are what
  their rules inject, byte for byte.
"""

from __future__ import annotations

import itertools
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
GUIDE = REPO / "docs" / "guide"
MAX_README_LINES = 150

# A backticked token is taken for a repository path if it has a slash or a file suffix
# from this list; placeholders (<preset>), options (=), calls and absolute paths are not.
_PATH_SUFFIXES = (
    "py", "yaml", "yml", "md", "json", "csv", "ipynb", "html", "png", "pdf", "lock", "cff",
    "smk", "tsv", "rst", "toml", "txt",
)  # fmt: skip
_TOKEN = re.compile(r"`([^`\s]+)`")
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.M | re.S)


def _documents() -> list[Path]:
    return [README, *sorted(GUIDE.glob("*.md"))]


def _slug(heading: str) -> str:
    """GitHub's (and MyST's ``myst_heading_anchors``) anchor of a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = _FENCE.sub("", path.read_text())
    return {_slug(m.group(1)) for m in re.finditer(r"^#+ (.+?)(?: \{#[^}]*\})?$", text, re.M)}


def _expand_braces(token: str) -> list[str]:
    """`a.{json,md}` -> [a.json, a.md], every brace group expanded."""
    parts = re.split(r"\{([^{}]*,[^{}]*)\}", token)
    choices = [[p] if i % 2 == 0 else p.split(",") for i, p in enumerate(parts)]
    return ["".join(c) for c in itertools.product(*choices)]


def _is_path(token: str) -> bool:
    if token.startswith(("/", "~", "-")) or re.search(r"[<>=():@$…]", token):
        return False
    if re.fullmatch(r"\.\w+", token):  # a suffix (`.html`), not a file
        return False
    return "/" in token or ("." in token and token.rsplit(".", 1)[-1] in _PATH_SUFFIXES)


def _ignored(path: str) -> bool:
    proc = subprocess.run(
        ["git", "check-ignore", "-q", "--no-index", path], cwd=REPO, capture_output=True
    )
    return proc.returncode == 0


def missing_paths(text: str, base: Path) -> list[str]:
    """Every relative link (from ``base``) and backticked path (from the repository root)
    in ``text`` that neither exists nor is ignored by git; a line that says "not committed"
    names outputs that a run writes, and is exempt."""
    missing = []
    for line in text.splitlines():
        for target in _LINK.findall(line):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            file, _, anchor = target.partition("#")
            path = (base / file).resolve()
            if not path.exists():
                missing.append(target)
            elif anchor and path.is_file() and anchor not in _anchors(path):
                missing.append(target)
        if "not committed" in line:
            continue
        for token in _TOKEN.findall(line):
            if not _is_path(token):
                continue
            for path in _expand_braces(token):
                found = list(REPO.glob(path)) if "*" in path else [REPO / path]
                if not any(p.exists() for p in found) and not _ignored(path):
                    missing.append(path)
    return missing


# ---------------------------------------------------------------- the build


def test_the_docs_build_without_warnings(tmp_path: Path) -> None:
    """`make docs`'s command: -W turns every Sphinx warning into a failure."""
    html = tmp_path / "html"
    status = ["git", "status", "--porcelain", "--ignored=no", "--", "docs", "results", "figures"]
    before = subprocess.run(status, cwd=REPO, capture_output=True, text=True).stdout
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         str(REPO / "docs"), str(html)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    # the build writes only into its output directory
    assert subprocess.run(status, cwd=REPO, capture_output=True, text=True).stdout == before
    api = (html / "api.html").read_text()
    for name in ("simulate", "CoalitionalController", "make_step", "FlowNetwork", "from_links"):
        assert name in api
    index = (html / "index.html").read_text()
    for page in GUIDE.glob("*.md"):  # the glob toctree lists every guide page
        assert (html / "guide" / f"{page.stem}.html").exists(), page.name
        assert f"guide/{page.stem}.html" in index, page.name
    # the tutorial is rendered from its committed outputs (nothing is executed)
    executed = json.loads((REPO / "results/notebooks/custom_network.ipynb").read_text())
    printed = [
        "".join(o["text"]).splitlines()[0]
        for cell in executed["cells"]
        for o in cell.get("outputs", [])
        if o.get("output_type") == "stream"
    ]
    tutorial = (html / "tutorial" / "custom_network.html").read_text()
    assert printed and all(line in tutorial for line in printed)
    assert tutorial.count("<img") >= 2
    # the robustness page carries the generated summary, and its figures
    robustness = (html / "guide" / "robustness.html").read_text()
    summary = json.loads((REPO / "results/robustness/laptop/summary.json").read_text())
    assert summary["findings"][0] in robustness and "robustness_claims.png" in robustness


def test_make_docs_runs_the_same_command() -> None:
    makefile = (REPO / "Makefile").read_text()
    recipe = makefile.split("\ndocs:")[1].split("\n\n")[0]
    assert "sphinx-build -W --keep-going -q -b html docs docs/_build/html" in recipe
    assert "docs/_build/" in (REPO / ".gitignore").read_text().splitlines()


# ---------------------------------------------------------------- the README


def test_readme_is_a_front_page_with_a_table_of_contents() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= MAX_README_LINES
    contents = next(p for p in text.split("\n\n") if p.startswith("**Contents:**"))
    linked = set(re.findall(r"\]\(#([^)]+)\)", contents))
    sections = {_slug(h) for h in re.findall(r"^## (.+)$", _FENCE.sub("", text), re.M)}
    assert linked == sections


def test_every_path_in_the_readme_and_the_guide_exists() -> None:
    missing = {doc.name: missing_paths(doc.read_text(), doc.parent) for doc in _documents()}
    assert {name: paths for name, paths in missing.items() if paths} == {}


def test_the_path_check_finds_what_is_missing() -> None:
    text = (
        "see `src/coal/no_such_module.py` and [the guide](docs/guide/nowhere.md),\n"
        "[a heading](README.md#no-such-heading), `results/table1.{json,nope}`\n"
        "these exist or are ignored: `src/coal/`, `config/sweep/*.yaml`, `results/sim/x.json`,\n"
        "`.html`, `results/…`; a glob that matches nothing: `no/such/*.glob`\n"
        "[quickstart](README.md#quickstart), `coal.study.cli`, `horizon=12`, `<preset>/x.md`\n"
        "`results/notebooks/nothing.html` (not committed)\n"
    )
    assert missing_paths(text, REPO) == [
        "docs/guide/nowhere.md",
        "src/coal/no_such_module.py",
        "README.md#no-such-heading",
        "results/table1.nope",
        "no/such/*.glob",
    ]


def tracker_references(text: str) -> list[str]:
    """Mentions of an issue number: a tracker that a reader of the repository cannot see."""
    return re.findall(r"(?:\b[Ii]ssue \d+|(?<![\w&])#\d+)\b", _FENCE.sub("", text))


def test_no_page_points_to_the_issue_tracker() -> None:
    assert tracker_references("The robustness study (issue 10) sweeps; see #12.") == [
        "issue 10",
        "#12",
    ]
    found = {doc.name: tracker_references(doc.read_text()) for doc in _documents()}
    assert {name: refs for name, refs in found.items() if refs} == {}


def test_readme_snippet_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """The custom-network snippet, run as it is written except for a shorter run."""
    section = README.read_text().split("## Your own network")[1]
    snippet = section.split("```python\n")[1].split("```")[0]
    assert len(snippet.splitlines()) <= 12
    short, n = re.subn(r'"steps": \d+', '"steps": 4', snippet)
    assert n == 1
    exec(compile(short, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == ["CEN", "DEC", "COO(b)"]
    assert all(float(line.split()[1]) > 0 for line in printed)


def test_readme_robustness_verdict_is_the_committed_summary() -> None:
    summary = json.loads((REPO / "results/robustness/laptop/summary.json").read_text())
    section = README.read_text().split("## Robustness")[1].split("\n## ")[0]
    assert f"{summary['n_points']} points" in section
    for finding in summary["findings"]:
        assert f"- {finding}" in section
    # the one hand-written line: the claims' verdicts and counts on the near set
    verdicts = {v["claim"]: v for v in summary["verdicts"]}
    categories = {v["category"] for v in verdicts.values()}
    assert len(categories) == 1 and f"every claim is {categories.pop()}" in section
    near = summary["consistent_set"]["within_5pct"]["n"]
    assert f"On the {near} points within 5 %" in section
    line = " ".join(section.split("every claim is")[1].split("\n\n")[0].split())
    stated = {}
    for claims, holds in re.findall(r"claims? ([\d, and]+?) (?:holds? )?on (\d+)", line):
        for number in re.findall(r"\d+", claims):
            stated[f"claim_{number}"] = int(holds)
    assert stated == {c: v["fraction"]["n_holds"] for c, v in verdicts.items()}
    assert all(v["fraction"]["n_evaluated"] == near for v in verdicts.values())
    assert "figures/robustness_claims.png" in section


def test_readme_layout_lists_every_top_level_entry() -> None:
    layout = README.read_text().split("## Layout")[1].split("\n## ")[0]
    listed = {t.rstrip("/").split("/")[0] for t in re.findall(r"^\| ([^|]+)\|", layout, re.M)
              for t in _TOKEN.findall(t)}  # fmt: skip
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    assert {p.split("/")[0] for p in tracked} <= listed


def test_readme_says_what_setup_downloads_and_how_long_the_commands_take() -> None:
    quickstart = README.read_text().split("## Quickstart")[1].split("\n## ")[0]
    commands = quickstart.split("```sh\n")[1].split("```")[0]
    assert [line.split("#")[0].strip() for line in commands.splitlines()] == [
        "make reproduce",
        "make test",
    ]
    assert all(re.search(r"about \d+ min", line) for line in commands.splitlines())
    assert "PyPI" in quickstart and "make report" in quickstart


def test_readme_keeps_the_census_markers() -> None:
    text = README.read_text()
    section = text.split("## Which readings reproduce Table I")[1].split("\n## ")[0]
    start, end = "<!-- identification:start -->", "<!-- identification:end -->"
    assert text.count(start) == text.count(end) == 1
    assert section.index(start) < section.index(end)
    assert "census" in section


# ---------------------------------------------------------------- generated blocks


def _rule_body(rule_file: str, rule: str) -> str:
    text = (REPO / "workflow" / "rules" / rule_file).read_text()
    return text.split(f"rule {rule}:")[1].split("\nrule ")[0]


def _rule_readme_param(rule_file: str, rule: str) -> str:
    """The page a readme rule injects into: its `readme=` param."""
    return re.search(r'\breadme="([^"]+)"', _rule_body(rule_file, rule)).group(1)  # type: ignore[union-attr]


def _rule_module(rule_file: str, rule: str) -> str:
    """The module a readme rule runs (`-m MODULE readme`, or its `module=` param)."""
    body = _rule_body(rule_file, rule)
    found = re.search(r"-m ([\w.]+) readme", body) or re.search(r'module="([\w.]+) readme', body)
    return found.group(1)  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("rule_file", "rule", "section", "source"),
    [
        ("check.smk", "readme", "table1", "results/table1.md"),
        (
            "robustness_analysis.smk", "robustness_readme", "robustness",
            "results/robustness/laptop/summary.md",
        ),
    ],
)  # fmt: skip
def test_generated_blocks_are_what_their_rules_inject(
    tmp_path: Path, rule_file: str, rule: str, section: str, source: str
) -> None:
    target = _rule_readme_param(rule_file, rule)
    page = tmp_path / Path(target).name
    page.write_bytes((REPO / target).read_bytes())
    proc = subprocess.run(
        [sys.executable, "-m", _rule_module(rule_file, rule), "readme", "--section", section,
         "--table", str(REPO / source), "--readme", str(page), "--stamp", str(tmp_path / "s")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert page.read_bytes() == (REPO / target).read_bytes()


def test_the_robustness_block_lives_in_the_guide() -> None:
    assert _rule_readme_param("robustness_analysis.smk", "robustness_readme") == (
        "docs/guide/robustness.md"
    )
    assert "<!-- robustness:start -->" not in README.read_text()


# ---------------------------------------------------------------- the guide's facts


def test_guide_pairing_seeds_are_the_workflow_settings() -> None:
    assumptions = (GUIDE / "assumptions.md").read_text()
    row = next(line for line in assumptions.splitlines() if line.startswith("| `pairing_seeds`"))
    lo, hi = map(int, re.search(r"\| (\d+)–(\d+) \|", row).groups())  # type: ignore[union-attr]
    seeds = yaml.safe_load((REPO / "config/workflow.yaml").read_text())["pairing_seeds"]
    assert list(range(lo, hi + 1)) == seeds


def test_guide_lists_every_committed_notebook_and_only_those() -> None:
    notebooks = (GUIDE / "notebooks.md").read_text()
    table = notebooks.split("| Notebook | Executed copy | Rendered | Writes |")[1].split("\n\n")[0]
    tracked = set(
        subprocess.run(
            ["git", "ls-files", "results/notebooks"], cwd=REPO, capture_output=True, text=True
        ).stdout.split()
    )
    rows = [line for line in table.splitlines() if line.startswith("| `notebooks/")]
    listed = set()
    for row in rows:
        for cell in row.split("|")[2:4]:
            path = re.search(r"`([^`]+)`", cell).group(1)  # type: ignore[union-attr]
            assert path in tracked or "(not committed)" in cell, row
            listed.add(path)
    assert tracked <= listed


def test_documented_lock_command_is_the_makefiles() -> None:
    makefile = (REPO / "Makefile").read_text()
    make_cmd = makefile.split("LOCK_CMD = ")[1].split("\n\n")[0].replace("\\\n", " ")
    development = (GUIDE / "development.md").read_text()
    documented = next(
        block for block in development.split("```sh\n")[1:] if block.startswith("uv pip compile")
    ).split("```")[0]
    assert shlex.split(documented.replace("\\\n", " ")) == shlex.split(make_cmd)


def test_readme_census_verdict_is_the_committed_summary() -> None:
    summary = json.loads((REPO / "results/identification/laptop/summary.json").read_text())
    block = (
        README.read_text()
        .split("<!-- identification:start -->")[1]
        .split("<!-- identification:end -->")[0]
    )
    text = " ".join(block.split())
    assert f"{summary['cells']} cells, {summary['runs']} closed-loop runs" in text
    assert f"**{summary['consistent']['cells']}** readings" in text
    assert f"**{summary['printed']['cells']}** print exactly" in text
    v = summary["verdicts (1 %)"]
    assert f"fails on {v['5']['of'] - v['5']['holds']} of {v['5']['of']}" in text
    assert f"holds on {v['6']['holds']} of {v['6']['of']}" in text
    pinned = summary["pinned (1 %)"]
    assert pinned["bargaining_period"]["consistent values"] == [1]
    assert pinned["table_cost"]["consistent values"] == ["stage"]
    assert 30 in pinned["steps"]["excluded"] and 4 in pinned["horizon"]["excluded"]
    for free in ("pairing", "standing_chi", "coalition_lifetime", "input_weight", "input_max"):
        assert not pinned[free]["excluded"], free
