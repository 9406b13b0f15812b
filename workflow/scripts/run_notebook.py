"""Execute one parameterised notebook with papermill and render it to HTML (every notebook rule).

Run by Snakemake's ``script:`` directive (the rule ``notebook`` of
``workflow/rules/common.smk``, which every notebook rule extends with ``use rule``):
``input.notebook`` is executed with ``params.parameters`` into ``log.notebook``, then
rendered to ``output.html``; papermill's and the renderer's messages go to
``log.stderr``.

The kernel is ``coal``, registered inside the venv (``python -m ipykernel install
--sys-prefix --name coal``, done by ``make``); ``JUPYTER_PATH`` puts the venv's kernels
first, so no per-user Jupyter state can shadow it.

A failing notebook: papermill writes the executed copy, with the traceback in the failing
cell, to ``log.notebook`` (logs are kept when a job fails) and this script exits 1;
Snakemake then deletes the job's outputs. Every artifact a notebook writes goes through
coal's atomic writers (temporary file + rename), and so do the stripped notebook and the
HTML here, so an interrupted or failed job never leaves a plausible half-written file.

Rendering. papermill stamps the executed notebook with start/end times and durations, and
gives the cell it injects a random id; the stamps are removed and the id is made fixed (in
place) so a rerun writes the same bytes. The page opens offline: nbconvert's lab template
loads require.js, MathJax and mermaid from a CDN; none is needed here (no widgets, no
diagrams), so those blocks are left out and the page loads nothing from the network.
Without MathJax the few formulas of the Markdown cells show as their TeX source
(``$J_{12}^*$``), which reads as written; bundling MathJax (megabytes) into every page
would not. Figures are inline PNGs already. The reader wants the result first, so the HTML
leaves out the papermill parameter cells (``parameters``, ``injected-parameters``) and the
code of cells tagged ``hide-input`` (the set-up that checks the parameters), keeping their
output; the executed ``.ipynb`` keeps all of it.
"""

import logging
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jinja2
import nbformat
import yaml
from nbconvert import HTMLExporter
from nbconvert.preprocessors import TagRemovePreprocessor

from coal.results import atomic_write_text

KERNEL = "coal"
_JUPYTER = Path(sys.prefix) / "share" / "jupyter"
#: The kernel's environment: the venv's kernels first, no per-user platform dirs, no display.
ENV = {
    "JUPYTER_PATH": str(_JUPYTER),
    "JUPYTER_PLATFORM_DIRS": "1",
    "MPLBACKEND": "Agg",
    "PYDEVD_DISABLE_FILE_VALIDATION": "1",
}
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


def check_kernel() -> str | None:
    """Return why the kernel cannot start (it is not registered in the venv), or ``None``."""
    if (_JUPYTER / "kernels" / KERNEL / "kernel.json").is_file():
        return None
    return (
        f"Jupyter kernel {KERNEL} is not registered in {sys.prefix}: run make reproduce, or "
        f"{sys.executable} -m ipykernel install --sys-prefix --name {KERNEL}"
    )


def papermill_order(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``parameters`` in the order papermill's command line injects them.

    The workflow passed text as ``-r`` and everything else as ``-y`` (YAML, whose
    mappings ``yaml.safe_dump`` sorts), and papermill's command line injects the ``-y``
    values first. The same order, and the same YAML round trip, keep the injected cell of
    the executed notebooks, and so the committed notebooks, byte-identical.
    """
    as_yaml = {
        k: yaml.safe_load(yaml.safe_dump({k: v}))[k]
        for k, v in parameters.items()
        if not isinstance(v, str)
    }
    return {**as_yaml, **{k: v for k, v in parameters.items() if isinstance(v, str)}}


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


def render(executed: str | Path, html: str | Path) -> None:
    """Strip the executed notebook's stamps in place and render it to ``html`` (both atomic)."""
    nb = nbformat.read(executed, as_version=4)
    strip_timings(nb)
    atomic_write_text(executed, nbformat.writes(nb) + "\n")
    body, _ = exporter().from_notebook_node(nb)
    atomic_write_text(html, body)


def run(notebook: str, executed: str, html: str, parameters: Mapping[str, Any]) -> int:
    """Execute ``notebook`` into ``executed`` with ``parameters``, render it; the exit status."""
    import papermill

    os.environ.update(ENV)
    logging.basicConfig(level="INFO", format="%(message)s", force=True)
    try:
        papermill.execute_notebook(
            notebook,
            executed,
            parameters=papermill_order(parameters),
            kernel_name=KERNEL,
            cwd=".",
            progress_bar=False,
            log_output=True,
        )
    except papermill.PapermillExecutionError as exc:
        # the traceback is in the executed copy, `executed`; here its one-line summary
        print(f"{notebook} failed ({executed} holds the traceback): {exc}", file=sys.stderr)
        return 1
    render(executed, html)
    return 0


def main(smk: Any) -> int:
    """Run the rule's notebook (``smk``: Snakemake's ``snakemake`` object); the exit status."""
    problem = check_kernel()
    if problem is not None:
        print(problem, file=sys.stderr)
        return 1
    with open(smk.log.stderr, "w") as log:  # everything below, kernel output included
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        status = run(smk.input.notebook, smk.log.notebook, smk.output.html, smk.params.parameters)
        sys.stdout.flush()
        sys.stderr.flush()
    return status


if __name__ == "__main__":
    raise SystemExit(main(globals()["snakemake"]))
