"""mstd-bench: Monte Carlo benchmark of time-domain modal parameter estimators.

Public API: :func:`identify` (modal parameters of a response by ERA or MSTD).
"""

from importlib.metadata import PackageNotFoundError, version

from .api import Identification, identify

try:
    __version__ = version("mstd-bench")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["Identification", "__version__", "identify"]
