"""Make an executed notebook byte-stable and render it to a self-contained HTML page.

Usage: ``python workflow/scripts/render_notebook.py EXECUTED.ipynb OUT.html``

papermill stamps the executed notebook with start/end times and durations, and
gives the cell it injects a random id; the stamps are removed and the id is made
fixed (in place) so a rerun writes the same bytes. The HTML is written to
a temporary file and renamed, so it exists only when rendering succeeded.

The page opens offline: nbconvert's lab template loads require.js, MathJax and
mermaid from a CDN; none is needed here (no widgets, no diagrams), so those blocks
are left out and the page loads nothing from the network. Without MathJax the
few formulas of the Markdown cells show as their TeX source (``$J_{12}^*$``),
which reads as written; bundling MathJax (megabytes) into every page would not.
Figures are inline PNGs already. The reader wants the result first, so the
HTML leaves out the papermill parameter cells (``parameters``,
``injected-parameters``) and the code of cells tagged ``hide-input`` (the set-up
that checks the parameters), keeping their output; the executed ``.ipynb`` keeps
all of it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jinja2
import nbformat
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor

from coal.results import atomic_write_text

_TIMING_KEYS = ("start_time", "end_time", "duration")
#: Cells left out of the HTML, whole (their code sets paths; they print nothing).
REMOVE_CELL_TAGS = ("parameters", "injected-parameters")
#: Cells whose code is left out of the HTML, output kept.
REMOVE_INPUT_TAGS = ("hide-input",)
_OFFLINE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js_requirejs -%}{%- endblock html_head_js_requirejs -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
"""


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


def exporter() -> HTMLExporter:
    """Return the HTML exporter: the lab template without CDN scripts, tagged cells removed."""
    html = HTMLExporter(
        template_name="lab",
        extra_loaders=[jinja2.DictLoader({"offline.html.j2": _OFFLINE})],
        template_file="offline.html.j2",
    )
    html.register_preprocessor(
        TagRemovePreprocessor(
            remove_cell_tags=set(REMOVE_CELL_TAGS),
            remove_input_tags=set(REMOVE_INPUT_TAGS),
            enabled=True,
        ),
        enabled=True,
    )
    return html


def main(argv: list[str]) -> int:
    """Strip ``argv[0]`` in place and render it to ``argv[1]``."""
    executed, html = Path(argv[0]), Path(argv[1])
    nb = nbformat.read(executed, as_version=4)
    strip_timings(nb)
    atomic_write_text(executed, nbformat.writes(nb) + "\n")
    body, _ = exporter().from_notebook_node(nb)
    atomic_write_text(html, body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
