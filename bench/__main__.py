"""``python -m bench`` and the ``mstd-bench`` console script.

Kept free of heavy imports, so that a Ctrl-C at any instant, even while the command's modules
are still being imported, ends with one line and exit code 130 rather than a traceback; a closed
pipe (``mstd-bench verify RUN | head``) ends quietly.
"""

import atexit
import os
import signal
import sys

_interrupted = False


def _on_sigint(signum, frame):
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def _exit(code: int, message: str | None = None) -> None:
    """Report, run the exit handlers (joblib removes its shared-memory folders there) and exit.

    The interpreter's own finalisation is skipped on purpose: an interrupt that landed inside
    an extension module's import would make it end the process by SIGINT instead of ``code``.
    """
    if message:
        sys.stderr.write(f"mstd-bench: {message}\n")
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def main() -> None:
    """Run the command line."""
    from .errors import Stop

    signal.signal(signal.SIGINT, _on_sigint)
    try:
        from .cli import app

        app()
    except Stop as stop:
        _exit(stop.code, stop.message)
    except BrokenPipeError:
        # the reader went away: say nothing more, and let the final flush of stdout go to
        # /dev/null instead of raising again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        sys.exit(0)
    except BaseException as exc:
        # an interrupt outside a command's own handling (while importing, parsing options),
        # possibly seen by the code it hit as another error (numpy's import says
        # "initialization failed")
        if _interrupted or isinstance(exc, KeyboardInterrupt):
            _exit(130, "interrupted")
        raise


if __name__ == "__main__":
    main()
