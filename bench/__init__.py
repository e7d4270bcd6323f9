"""mstd-bench: Monte Carlo benchmark of time-domain modal parameter estimators.

Public API: :func:`identify` (modal parameters of a response by ERA, MSTD or another estimator)
and its result :class:`Identification`. They are imported on first use, so that importing the
package (as the command line does) costs nothing.
"""

__all__ = ["Identification", "__version__", "identify"]


def __getattr__(name: str):
    if name in ("identify", "Identification"):
        from . import api

        return getattr(api, name)
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("mstd-bench")
        except PackageNotFoundError:  # running from a source tree that is not installed
            return "0+unknown"
    raise AttributeError(f"module 'bench' has no attribute {name!r}")
