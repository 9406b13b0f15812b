"""Every documented command, on a fresh clone, leaves ``git status`` clean (issue 18, done-when).

One slow test drives them in one clone of the committed HEAD, in the order a new
user would: ``make reproduce``, an experiment, ``coal run`` on the paper's grid and
on a network file, ``make docs``, ``make report``, ``make lab`` (as root where the
suite runs as root: it must pass ``--allow-root`` itself), then any command in
:data:`EXTRA_COMMANDS` (the hook for the robustness presets: each entry is a
documented command line and the time it may take), and after each one checks the
tree. To stay cheap it reuses this checkout's environments (``.venv`` and
``.venv-lab``; ``make -o`` keeps make from rebuilding them in the clone) with
``PYTHONPATH`` on the clone's ``src``, so that the clone's code is what runs.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shlex
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from conftest import end_group, run_child, spawn

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
VENV = BIN.parent
LAB_VENV = REPO / ".venv-lab"
TIMEOUT = 1800
#: The documentation a user copies commands from: the README and the user guide.
DOCS = "\n".join(
    p.read_text() for p in [REPO / "README.md", *sorted((REPO / "docs/guide").glob("*.md"))]
)

#: Documented commands other engineers own (the robustness presets): (argv, seconds).
#: Add e.g. ``([".venv/bin/snakemake", "-j2", "robustness", "--config", "sweep=smoke"], 900)``.
EXTRA_COMMANDS: list[tuple[list[str], float]] = []


def _documented(prefix: str) -> list[list[str]]:
    """The documented command lines that start with ``prefix`` (one per line, as typed)."""
    lines = re.findall(rf"^{re.escape(prefix)}.*$", DOCS, re.M)
    return [shlex.split(line.split("#", 1)[0]) for line in lines]


def _env(clone: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SNAKEMAKE", "JUPYTER"))}
    env["PYTHONPATH"] = str(clone / "src")
    env["JUPYTER_PATH"] = str(VENV / "share" / "jupyter")
    return env


def _run(clone: Path, argv: list[str], timeout: float = TIMEOUT) -> str:
    # The README's `.venv/bin/X` is this checkout's venv (the clone has none).
    if argv[0].startswith(".venv/bin/"):
        argv = [str(BIN / argv[0].removeprefix(".venv/bin/")), *argv[1:]]
    proc = run_child(
        argv, cwd=clone, env=_env(clone), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, timeout=timeout,
    )  # fmt: skip
    assert proc.returncode == 0, f"{shlex.join(argv)} failed:\n{proc.stdout[-4000:]}"
    return str(proc.stdout)


def _clean(clone: Path, after: str) -> None:
    status = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=clone, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert status == "", f"after {after}, git status shows:\n{status}"


def _make(clone: Path, *args: str) -> list[str]:
    """``make`` in the clone with this checkout's venv, never rebuilding it."""
    return ["make", "--no-print-directory", "-o", ".venv/.coal-ready", f"BIN={BIN}", *args]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _lab(clone: Path, tmp_path: Path) -> None:
    """``make lab`` (as the suite's user: root in CI) serves the clone's notebooks, then stops."""
    if not (LAB_VENV / ".coal-ready").is_file():  # as `make lab` would build it, once
        # The Makefile's target is relative (`.venv-lab/.coal-ready`): make matches target
        # names as written, so an absolute path would be "no rule to make target".
        _run(REPO, ["make", "--no-print-directory", f"{LAB_VENV.name}/.coal-ready"], 1200)
    port, token = _free_port(), secrets.token_hex(16)
    args = (
        f"--no-browser --ServerApp.ip=127.0.0.1 --ServerApp.port={port} "
        f"--ServerApp.port_retries=0 --IdentityProvider.token={token}"
    )
    env = _env(clone) | {
        "JUPYTER_CONFIG_DIR": str(tmp_path / "jconfig"),
        "JUPYTER_RUNTIME_DIR": str(tmp_path / "jruntime"),
        "JUPYTER_DATA_DIR": str(tmp_path / "jdata"),
        "HOME": str(tmp_path / "home"),
    }
    log = tmp_path / "lab.log"
    with log.open("w") as out:
        proc = spawn(
            ["make", "--no-print-directory", "-o", f"{LAB_VENV}/.coal-ready",
             f"LAB_VENV={LAB_VENV}", "lab", f"LAB_ARGS={args}"],
            cwd=clone, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        while True:
            assert proc.poll() is None, f"make lab exited:\n{log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"no lab on {port}:\n{log.read_text()[-3000:]}"
            req = urllib.request.Request(
                f"http://127.0.0.1:{port}/api/contents", headers={"Authorization": f"token {token}"}
            )
            try:
                with urllib.request.urlopen(req, timeout=5) as resp:
                    names = {item["name"] for item in json.loads(resp.read())["content"]}
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.5)
        assert "table1.ipynb" in names
        if os.geteuid() == 0:
            assert "passing --allow-root to jupyter lab" in log.read_text()
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: jupyter asks to confirm; a second stops
        time.sleep(0.5)
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=60)
        finally:
            end_group(proc.pid)


@pytest.mark.slow
def test_every_documented_command_leaves_a_fresh_clone_clean(tmp_path: Path) -> None:
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True, timeout=300)
    _clean(clone, "git clone")

    _run(clone, _make(clone, "reproduce"))  # the whole workflow: the runs are not committed
    assert (clone / "results/sim/cen.json").is_file()
    _clean(clone, "make reproduce")

    experiments = _documented(".venv/bin/snakemake -j2 --config")
    assert experiments, "the docs document no experiment"
    short = min(experiments, key=lambda argv: "steps=30" not in " ".join(argv))
    _run(clone, short)
    assert (clone / "experiments/short/results/table1.json").is_file()
    _clean(clone, shlex.join(short))

    runs = _documented(".venv/bin/coal run")
    assert any("--network" in argv for argv in runs), "the README documents no coal run --network"
    for argv in runs:
        # Written under experiments/ (ignored): the README's `--out FILE` in the tree root
        # would be an untracked file.
        out = argv.index("--out") + 1
        argv = [*argv[:out], f"experiments/{Path(argv[out]).name}", *argv[out + 1 :]]
        _run(clone, [*argv, "--set", "steps=3"] if "--network" not in argv else argv)
        _clean(clone, shlex.join(argv))

    _run(clone, _make(clone, "docs"))
    _clean(clone, "make docs")
    _run(clone, _make(clone, "report"))
    assert (clone / "results/report.html").is_file()
    _clean(clone, "make report")
    pth = sorted((LAB_VENV / "lib").glob("python3*/site-packages/*coal*.pth"))
    before = [p.read_text() for p in pth]
    _lab(clone, tmp_path)
    _clean(clone, "make lab")
    assert [p.read_text() for p in pth] == before, "make lab in the clone reinstalled .venv-lab"
    for argv, seconds in EXTRA_COMMANDS:
        _run(clone, argv, seconds)
        _clean(clone, shlex.join(argv))
