"""Sphinx configuration: the API reference of coal, from its numpydoc docstrings."""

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
]
# numpydoc renders the docstrings' sections; the member lists come from autodoc.
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
autodoc_typehints = "none"  # the signatures carry them; numpydoc lists the documented types
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
intersphinx_mapping: dict[str, tuple[str, None]] = {}
html_theme = "alabaster"
exclude_patterns = ["_build"]
nitpicky = False
