"""Make an executed notebook byte-stable and render it to HTML.

Usage: ``python workflow/scripts/render_notebook.py EXECUTED.ipynb OUT.html``

papermill stamps the executed notebook with start/end times and durations, and
gives the cell it injects a random id; the stamps are removed and the id is made
fixed (in place) so a rerun writes the same bytes. The HTML is written to
a temporary file and renamed, so it exists only when rendering succeeded.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbconvert import HTMLExporter

from coal.results import atomic_write_text

_TIMING_KEYS = ("start_time", "end_time", "duration")


def strip_timings(nb: nbformat.NotebookNode) -> None:
    """Remove papermill's and the kernel's wall-clock stamps from ``nb``, in place."""
    for meta in [nb.metadata.get("papermill", {})] + [
        c.metadata.get("papermill", {}) for c in nb.cells
    ]:
        for key in _TIMING_KEYS:
            meta.pop(key, None)
    for i, c in enumerate(nb.cells):
        c.metadata.pop("execution", None)
        if "injected-parameters" in c.metadata.get("tags", []):
            c["id"] = f"injected-parameters-{i}"


def main(argv: list[str]) -> int:
    """Strip ``argv[0]`` in place and render it to ``argv[1]``."""
    executed, html = Path(argv[0]), Path(argv[1])
    nb = nbformat.read(executed, as_version=4)
    strip_timings(nb)
    atomic_write_text(executed, nbformat.writes(nb) + "\n")
    body, _ = HTMLExporter(template_name="lab").from_notebook_node(nb)
    atomic_write_text(html, body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
