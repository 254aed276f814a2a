"""fesdiagram: assist-as-needed FES for foot drop as a Drake systems-framework block diagram.

Composition lives here (scenarios, builders, runners, logs, analysis, plots, CLI); the blocks
themselves live in the top-level ``systems`` package, which never imports this one.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("fesdiagram")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
