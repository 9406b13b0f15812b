"""The report page and a rendered notebook, opened in headless Chromium with the network off.

Each page is loaded in an ``<iframe>`` of a small harness page (same file:// origin,
``--allow-file-access-from-files``), which waits for it to load and settle, then
logs how many images the page holds and which did not load. Chromium writes every
console message of both pages to stderr (``--enable-logging=stderr``); the only
allowed ones are the harness's own. Any other message (an uncaught error, a
resource that failed to load, a script that tried the network) fails the test,
except the warnings named in :data:`BENIGN`.
The network is off: every host name resolves to nothing and every request goes to
a proxy that does not exist. The screenshot of each page is kept in the test's
temporary directory and, when ``COAL_ARTIFACTS`` names a directory, copied there.

Skipped, saying why, where Debian's ``chromium`` is not installed (``.ci/run``
installs it).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import run_child

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does)",
)
#: The launch flags: headless, no sandbox (root in CI), no first-run, background or sync
#: traffic, and no network at all.
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--allow-file-access-from-files",
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--proxy-server=http://127.0.0.1:9",
    "--proxy-bypass-list=<-loopback>",
    "--enable-logging=stderr",
    "--v=0",
    "--virtual-time-budget=15000",
    "--window-size=1280,1000",
]
MARK = "COAL-CHECK "
#: Console messages that are not errors, each with why. Chromium's log line does not
#: carry the level, so a warning has to be named here to be allowed.
BENIGN = {
    # Snakemake's report template inlines Tailwind's "play" build, which warns (a
    # console.warn) on every page load; it loads nothing (the page works offline).
    "cdn.tailwindcss.com should not be used in production",
}
HARNESS = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>harness</title></head>
<body style="margin:0">
<iframe id="page" style="width:1280px;height:1000px;border:0" src="PAGE_URL"></iframe>
<script>
const frame = document.getElementById("page");
frame.onload = () => setTimeout(() => {
  const doc = frame.contentDocument;
  const images = Array.from(doc.images);
  const broken = images.filter((i) => !(i.complete && i.naturalWidth > 0))
    .map((i) => i.src.slice(0, 80));
  console.log("MARK" + JSON.stringify({title: doc.title, images: images.length, broken}));
}, 3000);
</script>
</body></html>
"""


def _open(page: Path, tmp_path: Path) -> tuple[dict[str, object], list[str], Path]:
    """Load ``page``; return the harness's verdict, the other console lines, the screenshot."""
    harness = tmp_path / f"harness-{page.stem}.html"
    harness.write_text(HARNESS.replace("PAGE_URL", page.as_uri()).replace("MARK", MARK))
    shot = tmp_path / f"{page.stem}.png"
    assert CHROMIUM is not None
    proc = run_child(
        [CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / f'profile-{page.stem}'}",
         f"--screenshot={shot}", harness.as_uri()],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=300,
    )  # fmt: skip
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    verdicts = [line for line in console if MARK in line]
    assert proc.returncode == 0 and verdicts, f"no verdict from the harness:\n{proc.stderr[-3000:]}"
    m = re.search(re.escape(MARK) + r'(\{.*\})", source', verdicts[-1])
    assert m, verdicts[-1]
    others = [line for line in console if MARK not in line and not any(b in line for b in BENIGN)]
    artifacts = os.environ.get("COAL_ARTIFACTS")
    if artifacts and shot.is_file():
        Path(artifacts).mkdir(parents=True, exist_ok=True)
        shutil.copy2(shot, Path(artifacts) / shot.name)
    return json.loads(m.group(1)), others, shot


@pytest.fixture(scope="module")
def report_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``make report`` on the committed results (what a fresh clone's page shows)."""
    page = tmp_path_factory.mktemp("report") / "report.html"
    proc = run_child(
        ["make", "--no-print-directory", "report", f"REPORT={page}"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:]
    return page


def test_the_harness_reports_a_broken_image_and_a_console_error(tmp_path: Path) -> None:
    """The check can fail: a page with a missing image and an error says so."""
    bad = tmp_path / "bad.html"
    bad.write_text(
        "<!DOCTYPE html><html><head><title>bad</title></head><body>"
        '<img src="missing.png"><script>console.error("boom")</script></body></html>'
    )
    verdict, others, _ = _open(bad, tmp_path)
    assert verdict["images"] == 1 and len(verdict["broken"]) == 1  # type: ignore[arg-type]
    assert any("boom" in line for line in others)


def test_a_page_that_needs_the_network_fails_offline(tmp_path: Path) -> None:
    cdn = tmp_path / "cdn.html"
    cdn.write_text(
        "<!DOCTYPE html><html><head><title>cdn</title>"
        '<script src="https://cdnjs.cloudflare.com/ajax/libs/require.js/2.1.10/require.min.js">'
        "</script></head><body><script>require([], () => 0)</script></body></html>"
    )
    _, others, _ = _open(cdn, tmp_path)
    assert others, "a page that loads a CDN script must fail offline"


def test_a_rendered_notebook_opens_offline_with_its_figures(tmp_path: Path) -> None:
    page = REPO / "results/notebooks/fig_coalitions.html"
    verdict, others, shot = _open(page, tmp_path)
    assert not others, "\n".join(others)
    assert verdict["images"] and not verdict["broken"], verdict  # Fig. 2, inline
    assert shot.stat().st_size > 10_000


def test_the_report_page_opens_offline(report_page: Path, tmp_path: Path) -> None:
    verdict, others, shot = _open(report_page, tmp_path)
    assert not others, "\n".join(others)
    assert not verdict["broken"], verdict
    assert shot.stat().st_size > 10_000
