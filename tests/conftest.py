"""Shared fixtures. No global RNG: every random draw below comes from a seeded Generator."""

from __future__ import annotations

import os

# One BLAS thread for the whole session and every process it starts: small batched products
# are many times slower when two test processes' BLAS threads oversubscribe two cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from bench.config import parse_config  # noqa: E402
from bench.signals import Mode, SignalModel  # noqa: E402

_BLAS = threadpool_limits(limits=1, user_api="blas")  # numpy may have started its threads already

# Property tests are derandomised by default, so CI is a fixed, reproducible set of examples;
# `MSTD_BENCH_HYPOTHESIS=explore pytest -k never_traceback` searches afresh, with many more.
_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
settings.register_profile("ci", derandomize=True, max_examples=60, **_COMMON)
settings.register_profile("explore", max_examples=2000, **_COMMON)
settings.load_profile(os.environ.get("MSTD_BENCH_HYPOTHESIS", "ci"))


def note_signal(unit: str = "rad/s", samples: int = 200) -> SignalModel:
    """The Note's two-mode signal."""
    return SignalModel((Mode(1.0, 1.0, 0.02), Mode(1.2, 1.2, 0.02)), 0.2, samples, unit)


def study_doc(**sweep) -> dict:
    """A small valid config document; ``sweep`` entries override [sweep]."""
    doc = {
        "name": "t",
        "signal": {
            "samples": 200, "dt": 0.2, "frequency_unit": "rad/s",
            "modes": [
                {"amplitude": 1.0, "frequency": 1.0, "damping": 0.02},
                {"amplitude": 1.2, "frequency": 1.2, "damping": 0.02},
            ],
        },
        "sweep": {"columns": [60, 100, 140], "snr_db": [10.0, 0.0], "realisations": 6, "seed": 7},
        "estimate": {"methods": ["era", "mstd"], "order": 4},
        "run": {"jobs": 1, "chunk": 4},
    }
    doc["sweep"].update(sweep)
    return doc


@pytest.fixture
def small_config():
    return parse_config(study_doc())


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
