"""The peer adapters (bench.peers): exact recovery, agreement with our ERA, the batch contract.

Every peer here builds exactly our shifted Hankel pair (H1, H2) and computes ERA's state matrix
(PyDMD a diagonal similarity of it), so on any record its poles must equal bench.kernels.era's to
rounding: the tolerance below is 1e-12 (absolute, |z| ~ 1), against a largest difference of
5.2e-15 seen over 5,000 records at 10 and 0 dB, c = 60 .. 140 (and below 5e-15 for orders 2 to
12). A peer that is not installed skips its tests.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import numpy as np
import pytest

from bench import peers
from bench.kernels import era

from .helpers import largest_gap, note_signal

NAMES = tuple(n for n, p in peers.PEERS.items() if p.excitations == ("impulse",))
DT, SAMPLES, ORDER = 0.2, 200, 4


def _peer(name):
    """The adapter of ``name``, skipping the test when its package is not installed."""
    pytest.importorskip(peers.PEERS[name].distribution, reason=f"{name} is not installed")
    return peers.PEERS[name].estimate


def _clean() -> np.ndarray:
    """The Note's noise-free record: A = (1, 1.2), w = (1.0, 1.2) rad/s, zeta = 0.02, N = 200."""
    t = np.arange(SAMPLES) * DT
    out = np.zeros(SAMPLES)
    for a, w in ((1.0, 1.0), (1.2, 1.2)):
        zeta = 0.02
        out += a * np.exp(-zeta * w * t) * np.sin(np.sqrt(1 - zeta**2) * w * t)
    return out


def _noisy(records: int, snr_db: float, seed: int) -> np.ndarray:
    y = _clean()
    sigma = np.sqrt(np.mean(y**2) / 10 ** (snr_db / 10))
    return y + sigma * np.random.default_rng(seed).standard_normal((records, SAMPLES))


def test_signal_is_the_notes():
    # the record built here is the one the rest of the suite uses
    np.testing.assert_allclose(_clean(), note_signal().clean(), rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", NAMES)
def test_agrees_with_our_era_on_noisy_data(name):
    estimate = _peer(name)
    for k, columns in enumerate((60, 100, 140)):
        y = _noisy(8, 10.0, seed=k)
        z = estimate(y, columns=columns, order=ORDER, dt=DT)
        ours = era(y, columns, ORDER).poles
        assert np.isfinite(ours).all() and np.isfinite(z).all()
        gaps = [largest_gap(a, b) for a, b in zip(ours, z, strict=True)]
        assert max(gaps) < 1e-12, (columns, gaps)


def test_control_matches_our_era_sorted_poles():
    # the brief form of the check above, for the peer whose Hankel is ours by construction
    estimate = _peer("control-era")
    y = _noisy(5, 10.0, seed=42)
    z = estimate(y, columns=90, order=ORDER, dt=DT)
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(era(y, 90, ORDER).poles),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_batch_contract(name):
    estimate = _peer(name)
    y = _noisy(6, 10.0, seed=3)
    y[2] = 0.0  # the peer fails (or finds no poles): a NaN row
    y[4, 7] = np.nan  # a non-finite sample: a NaN row, the peer is not called
    z = estimate(y, columns=100, order=ORDER, dt=DT)
    assert z.shape == (6, ORDER) and z.dtype == np.complex128
    assert np.isnan(z[[2, 4]]).all()
    assert np.isfinite(z[[0, 1, 3, 5]]).all()
    # each record on its own gives the same row, bit for bit
    rows = np.concatenate([estimate(y[k: k + 1], columns=100, order=ORDER, dt=DT)
                           for k in range(len(y))])
    np.testing.assert_array_equal(z, rows)
    # numpy integers are integers (PyDMD would read a numpy svd_rank as "no truncation")
    z64 = estimate(y, columns=np.int64(100), order=np.int64(ORDER), dt=np.float64(DT))
    np.testing.assert_array_equal(z, z64)
    # an empty batch is a (0, order) answer
    assert estimate(y[:0], columns=100, order=ORDER, dt=DT).shape == (0, ORDER)


@pytest.mark.parametrize("name", NAMES)
def test_silent(name, capfd):
    """Nothing printed (to either stream, C level included), warned or drawn, failures included."""
    estimate = _peer(name)
    y = _noisy(3, 10.0, seed=5)
    y[1] = 0.0
    y[2, 0] = np.inf
    estimate(y[:1], columns=100, order=ORDER, dt=DT)  # first use: imports are out of the record
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate(y, columns=100, order=ORDER, dt=DT)
        estimate(_clean()[None], columns=60, order=ORDER, dt=DT)  # rank 4: PyDMD would warn
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    assert [str(w.message) for w in caught] == []
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_failures_are_counted_but_programming_errors_propagate(monkeypatch):
    control = pytest.importorskip("control", reason="control-era is not installed")
    y = _noisy(3, 10.0, seed=8)
    real = control.eigensys_realization
    calls = []

    def failing_second(data, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise np.linalg.LinAlgError("SVD did not converge")
        return real(data, *args, **kwargs)

    monkeypatch.setattr(control, "eigensys_realization", failing_second)
    z = peers.control_era(y, columns=100, order=ORDER, dt=DT)
    assert np.isnan(z[1]).all() and np.isfinite(z[[0, 2]]).all()

    def broken(*args, **kwargs):
        raise TypeError("unexpected keyword argument")

    monkeypatch.setattr(control, "eigensys_realization", broken)
    with pytest.raises(TypeError, match="unexpected keyword"):
        peers.control_era(y, columns=100, order=ORDER, dt=DT)


def test_pyyeti_pair_dropped_by_its_selection_is_nan(monkeypatch):
    # pyYeti's mode selection drops a pair whose indicators are NaN (degenerate data, even with
    # every limit open): the poles it keeps are its answer, the rest of the row is NaN
    _peer("pyyeti-era")
    import pyyeti.era

    real = pyyeti.era.ERA

    def first_pair_only(*args, **kwargs):
        fit = real(*args, **kwargs)
        fit.eigs = fit.eigs[:2]
        return fit

    y = _noisy(2, 10.0, seed=9)
    full = peers.pyyeti_era(y, columns=100, order=ORDER, dt=DT)
    monkeypatch.setattr(pyyeti.era, "ERA", first_pair_only)
    z = peers.pyyeti_era(y, columns=100, order=ORDER, dt=DT)
    assert z.shape == (2, ORDER)
    np.testing.assert_array_equal(z[:, :2], full[:, :2])
    assert np.isnan(z[:, 2:]).all()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("kwargs, needle", [
    (dict(y=np.zeros(SAMPLES)), "must be (R, N)"),
    (dict(columns=0), "columns=0"),
    (dict(columns=SAMPLES - 2), f"columns={SAMPLES - 2}"),
    (dict(columns=100.0), "columns=100.0: must be an integer"),
    (dict(order=0), "order=0"),
    (dict(order=True), "order=True: must be an integer"),
    (dict(dt=0.0), "dt=0.0"),
    (dict(dt=float("nan")), "dt=nan"),
    (dict(dt="0.2"), "dt='0.2'"),
])
def test_bad_arguments_are_named(name, kwargs, needle):
    # checked before the peer is imported: these run whether or not it is installed
    args = dict(y=np.zeros((2, SAMPLES)), columns=100, order=ORDER, dt=DT) | kwargs
    y = args.pop("y")
    with pytest.raises(ValueError) as info:
        peers.PEERS[name].estimate(y, **args)
    assert needle in str(info.value)


def test_pyyeti_needs_an_even_order():
    with pytest.raises(ValueError, match="order=3: pyyeti-era needs an even order"):
        peers.pyyeti_era(np.zeros((1, SAMPLES)), columns=100, order=3, dt=DT)


def test_available(monkeypatch):
    import importlib.util

    for name, peer in peers.PEERS.items():
        assert peers.available(name) is (importlib.util.find_spec(peer.distribution) is not None)
    monkeypatch.setitem(peers.PEERS, "ghost", peers.Peer(peers.control_era,
                                                         "no_such_package_mstd_bench", "none"))
    assert peers.available("ghost") is False
    with pytest.raises(ValueError, match="peer='nope': must be one of control-era, pydmd-hankel"):
        peers.available("nope")
    with pytest.raises(dataclasses.FrozenInstanceError):
        peers.PEERS["control-era"].summary = "changed"


def test_importing_the_module_imports_no_peer():
    code = ("import sys, bench.peers as p\n"
            "assert all(isinstance(p.available(n), bool) for n in p.PEERS)\n"
            "print(sorted(m for m in ('control', 'pydmd', 'pyyeti', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stderr


def test_the_peers_leave_numpys_print_options_as_they_were():
    """pyYeti's modules set numpy's legacy (1.13) printing when first imported, which writes
    numpy floats with 12 digits: tables written after a peer ran must keep full precision.
    In a fresh process, where each installed peer's first import happens."""
    names = [n for n in NAMES if peers.available(n)]
    code = ("import numpy as np, pandas as pd\n"
            "from bench import peers\n"
            "before = np.get_printoptions()\n"
            f"for name in {names!r}:\n"
            "    peers.PEERS[name].estimate(np.zeros((1, 200)), columns=100, order=4, dt=0.2)\n"
            "    print(name, np.get_printoptions() == before,"
            " pd.DataFrame({'x': [0.1 + 0.2]}).to_csv(index=False).split()[1])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [w for n in names for w in (n, "True", "0.30000000000000004")], \
        out.stdout
