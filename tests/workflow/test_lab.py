"""JupyterLab from its own lock, and the jobs' environment kept free of its server stack.

JupyterLab's server pulls in ``jsonschema[format-nongpl]`` and with it
``rfc3987-syntax``, which jsonschema imports whenever a notebook is validated (about
1 s per process). So ``make lab`` builds ``.venv-lab`` from ``environment-lab.lock``
and every workflow job runs in ``.venv`` (``environment.lock``), which must not have it.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LAB_VENV = REPO / ".venv-lab"
#: The jupyter server's packages: none may be in the jobs' environment.
SERVER_STACK = ["rfc3987-syntax", "jupyterlab", "jupyter-server", "jupyterlab-server"]
#: What the jobs import to run and render a notebook, and a notebook validation,
#: which is where jsonschema would load its format checkers.
JOB_IMPORTS = (
    "import sys, nbformat, jsonschema, papermill, nbconvert; "
    "nb = nbformat.read('notebooks/fig_states.ipynb', as_version=4); nbformat.validate(nb); "
    "loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'rfc3987_syntax'); "
    "assert not loaded, loaded"
)


def _pins(lock: Path) -> dict[str, str]:
    """Package name -> pinned version of a uv/pip-compile lock."""
    text = lock.read_text()
    pins = dict(re.findall(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+) \\$", text, re.M))
    assert pins, f"no pins in {lock}"
    return {re.sub(r"[-_.]+", "-", name).lower(): version for name, version in pins.items()}


def _hashes(lock: Path) -> dict[str, set[str]]:
    """Package name -> its set of sha256 hashes."""
    out: dict[str, set[str]] = {}
    for block in re.split(r"\n(?=[A-Za-z0-9])", lock.read_text()):
        m = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==", block)
        if m:
            name = re.sub(r"[-_.]+", "-", m.group(1)).lower()
            out[name] = set(re.findall(r"--hash=sha256:([0-9a-f]{64})", block))
    return out


# ---------------------------------------------------------------- the jobs' environment


def test_jobs_environment_has_no_jupyter_server_stack() -> None:
    # The tests run in the jobs' environment (.venv), as every workflow job does.
    installed = []
    for name in SERVER_STACK:
        try:
            importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            continue
        installed.append(name)
    assert not installed, f"installed in {sys.prefix}: {installed}"
    assert not set(SERVER_STACK) & set(_pins(REPO / "environment.lock"))


def test_jobs_do_not_import_rfc3987_syntax() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", JOB_IMPORTS],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]


def test_lab_lock_adds_jupyterlab_and_agrees_with_the_jobs_lock() -> None:
    jobs, lab = REPO / "environment.lock", REPO / "environment-lab.lock"
    jobs_pins, lab_pins = _pins(jobs), _pins(lab)
    assert {"jupyterlab", "jupyter-server", "ipykernel", "hatchling"} <= set(lab_pins)
    # coal's runtime dependencies, for the kernel that runs in .venv-lab
    assert {"numpy", "scipy", "cvxpy-base", "clarabel", "pyyaml", "matplotlib"} <= set(lab_pins)
    shared = set(jobs_pins) & set(lab_pins)
    differ = {n: (jobs_pins[n], lab_pins[n]) for n in shared if jobs_pins[n] != lab_pins[n]}
    assert not differ, f"environment-lab.lock is not constrained by environment.lock: {differ}"
    jobs_hashes, lab_hashes = _hashes(jobs), _hashes(lab)
    assert all(lab_hashes[n] and lab_hashes[n] <= jobs_hashes[n] for n in shared)
    # The workflow's own tools stay out of the lab.
    assert "snakemake" not in lab_pins and "pytest" not in lab_pins


# ---------------------------------------------------------------- `make lab`


@pytest.mark.parametrize(("uid", "root"), [("0", True), ("1000", False)])
def test_make_lab_passes_allow_root_exactly_when_root(uid: str, root: bool) -> None:
    if shutil.which("make") is None:
        pytest.fail("make is not installed")
    proc = subprocess.run(
        ["make", "--no-print-directory", "-n", "lab", f"LAB_UID={uid}"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    launch = next(line for line in proc.stdout.splitlines() if "jupyter lab" in line)
    assert ("--allow-root" in launch) == root, proc.stdout
    assert ("running as root" in proc.stdout) == root, proc.stdout


def test_every_notebook_runs_in_the_coal_kernel() -> None:
    for path in sorted((REPO / "notebooks").glob("*.ipynb")):
        spec = json.loads(path.read_text())["metadata"]["kernelspec"]
        assert spec["name"] == "coal" and spec["display_name"] == "Python (coal)", path.name


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _get(url: str, token: str) -> tuple[int, bytes]:
    req = urllib.request.Request(url, headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(req, timeout=10) as resp:
        return resp.status, resp.read()


@pytest.mark.slow
def test_make_lab_serves_jupyterlab_with_the_coal_kernel(tmp_path: Path) -> None:
    if shutil.which("make") is None:
        pytest.fail("make is not installed")
    port, token = _free_port(), secrets.token_hex(16)
    base = f"http://127.0.0.1:{port}"
    args = (
        f"--no-browser --ServerApp.ip=127.0.0.1 --ServerApp.port={port} "
        f"--ServerApp.port_retries=0 --IdentityProvider.token={token}"
    )
    # As root (CI on this machine), `make lab` itself must pass --allow-root: none here.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JUPYTER", "SNAKEMAKE"))}
    # No user or machine Jupyter state is read or written.
    env |= {
        "JUPYTER_CONFIG_DIR": str(tmp_path / "config"),
        "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
        "JUPYTER_DATA_DIR": str(tmp_path / "data"),
        "HOME": str(tmp_path / "home"),
    }
    log = tmp_path / "lab.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            ["make", "--no-print-directory", "lab", f"LAB_ARGS={args}"],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    try:
        # The first call builds .venv-lab from its lock (about a minute).
        deadline = time.monotonic() + 900
        status: int | None = None
        while time.monotonic() < deadline:
            assert proc.poll() is None, f"make lab exited early:\n{log.read_text()[-4000:]}"
            try:
                status, body = _get(f"{base}/api/status", token)
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.5)
        assert status == 200, f"no answer from {base}/api/status:\n{log.read_text()[-4000:]}"
        assert "started" in json.loads(body)
        said = "passing --allow-root to jupyter lab" in log.read_text()
        assert said == (os.geteuid() == 0), log.read_text()[-4000:]

        # Without the token the API refuses, so the token is what guards the server.
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"{base}/api/kernelspecs", timeout=10)
        refused.value.close()
        assert refused.value.code == 403

        status, body = _get(f"{base}/api/kernelspecs", token)
        assert status == 200
        specs = json.loads(body)["kernelspecs"]
        assert "coal" in specs, sorted(specs)
        argv = specs["coal"]["spec"]["argv"]
        kernel_python = Path(argv[0])
        assert kernel_python.parent.parent.resolve() == LAB_VENV.resolve(), argv
        # The lab serves notebooks/, and the kernel imports the working tree's coal.
        status, body = _get(f"{base}/api/contents", token)
        names = {item["name"] for item in json.loads(body)["content"]}
        assert {"table1.ipynb", "fig_states.ipynb", "fig_coalitions.ipynb"} <= names
        check = subprocess.run(
            [str(kernel_python), "-c", "import coal, ipykernel; print(coal.__file__)"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert check.returncode == 0, check.stderr
        assert Path(check.stdout.strip()).is_relative_to(REPO / "src")

        # Stop it through its API, as `jupyter lab` stops on Ctrl-C.
        req = urllib.request.Request(
            f"{base}/api/shutdown", method="POST", headers={"Authorization": f"token {token}"}
        )
        with urllib.request.urlopen(req, timeout=10):
            pass
        proc.wait(timeout=60)
        assert proc.returncode == 0, log.read_text()[-4000:]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=60)
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
