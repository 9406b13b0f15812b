"""Sphinx configuration: coal's user guide (MyST Markdown) and its API reference (numpydoc)."""

from importlib.metadata import version as _version

project = "coal"
author = "The coal developers"
copyright = author  # the footer's (c) line; no year, so the build never depends on the date
release = _version("coal")
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",  # the guide's .md pages and the tutorial notebook; registers myst-parser itself
]
# numpydoc renders the docstrings' sections; the member lists come from autodoc.
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
autodoc_typehints = "none"  # the signatures carry them; numpydoc lists the documented types
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
intersphinx_mapping: dict[str, tuple[str, None]] = {}

# The tutorial is shown from the outputs the workflow committed (rule custom_network):
# the docs build never runs a simulation, and shows exactly what results/ holds.
nb_execution_mode = "off"
# GitHub-style anchors for the guide's headings, so `page.md#a-heading` links resolve.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
exclude_patterns = ["_build", "jupyter_execute"]
nitpicky = False
