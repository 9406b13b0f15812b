"""The package's version, read from its installed metadata (written once, in pyproject.toml).

A module of its own, importing nothing of coal, so that ``coal --version``, the
result records (:mod:`coal.simulate`) and ``coal.__version__`` share one value
without any core module importing the package ``coal`` itself.
"""

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    __version__: str = version("coal")
except PackageNotFoundError:  # pragma: no cover - a source tree without install
    __version__ = "unknown"
