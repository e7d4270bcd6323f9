"""The output-only peer adapters (bench.peers): each against the algorithm of ours it implements.

Oracles, on the same noisy records: pyOMA2's SSI-dat is our ssi-dat and koma's covssi our ssi-cov
(one output) or next-mstd (several), to rounding (1e-10 on |z| ~ 1; seen: 3e-15); pyOMA2's
SSI-cov is Kung's shift (our kernels) on its own covariance matrix Y_f Y_p^T / j, to rounding;
oma-python's is our ssi-cov on its mean-removed, exponentially windowed correlations, to its
single precision (2e-5; seen: 1e-6). A peer that is not installed skips its tests.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np
import pytest

from bench import peers
from bench.kernels.ambient import correlations, estimate_ambient, from_correlations
from bench.kernels.contract import eigvals_or_nan
from bench.kernels.mimo import block_shift_matrix
from bench.kernels.statespace import modal_model, noise_variance, simulate
from bench.kernels.subspace import leading_svd

AMBIENT = tuple(n for n, p in peers.PEERS.items() if p.excitations == ("ambient",))
C, ORDER, SAMPLES = 12, 4, 1500


def _peer(name):
    peer = peers.PEERS[name]
    for module in (peer.distribution, *peer.requires):
        pytest.importorskip(module, reason=f"{name} is not installed ({peer.pypi})")
    return peer.estimate


def _records(outputs: int, records: int = 3, seed: int = 4) -> tuple[np.ndarray, float]:
    """Stationary records at 10 dB: the Note's two modes (one output) or a three-output frame."""
    if outputs == 1:
        model = modal_model([1.0, 1.2], [0.02, 0.02], 0.2)
    else:
        model = modal_model([1.0, 2.7], [0.02, 0.04], 0.2,
                            shapes=[[0.33, 0.59], [0.74, 0.33], [0.59, -0.74]],
                            participation=np.eye(2))
    g = np.random.default_rng(seed)
    y = simulate(model, g.standard_normal((records, SAMPLES, model.order)),
                 g.standard_normal((records, SAMPLES, outputs)), noise_variance(model, 10.0))
    return y, model.dt


def _gap(a, b) -> float:
    """Largest difference of two batches of poles, each row sorted (real, then imaginary part)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return float(max(np.abs(np.sort_complex(x) - np.sort_complex(w)).max()
                     for x, w in zip(a, b, strict=True)))


def _call(name, y, dt, references=None, columns=C, order=ORDER):
    return _peer(name)(y, columns=columns, order=order, dt=dt, lags=2 * columns + 1,
                       references=references)


@pytest.mark.parametrize(("outputs", "references"), [(1, None), (3, None), (3, (0, 2))])
def test_pyoma2_ssi_dat_is_our_ssi_dat(outputs, references):
    y, dt = _records(outputs)
    z = _call("pyoma2-ssi-dat", y, dt, references)
    ours = estimate_ambient(y, C, ORDER, ("ssi-dat",), references, 2 * C + 1, "svd")["ssi-dat"]
    assert _gap(z, ours.poles) < 1e-10


@pytest.mark.parametrize("outputs", [1, 3])
def test_koma_is_our_ssi_cov_on_one_output_and_next_mstd_on_several(outputs):
    y, dt = _records(outputs)
    z = _call("koma-covssi", y, dt)
    ours = estimate_ambient(y, C, ORDER, ("ssi-cov", "next-mstd"), None, 2 * C + 1, "svd")
    assert _gap(z, ours["next-mstd"].poles) < 1e-10
    if outputs == 1:
        assert _gap(z, ours["ssi-cov"].poles) < 1e-10
    else:  # a different subspace: the two estimates differ beyond rounding
        assert _gap(z, ours["ssi-cov"].poles) > 1e-6


@pytest.mark.parametrize(("outputs", "references"), [(1, None), (3, (0, 2))])
def test_pyoma2_ssi_cov_is_kungs_shift_on_its_data_hankel_covariances(outputs, references):
    y, dt = _records(outputs)
    z = _call("pyoma2-ssi-cov", y, dt, references)
    refs = list(range(outputs)) if references is None else list(references)
    lags = 2 * C + 1
    j = SAMPLES - lags
    # H[a, b] = (1 / j) sum_t y_{c + 1 + a + t} y_{c - b + t}^T, written out plainly
    future = np.concatenate([y[:, C + 1 + a:C + 1 + a + j, :] for a in range(C + 1)], axis=2)
    past = np.concatenate([y[:, C - b:C - b + j, :][:, :, refs] for b in range(C + 1)], axis=2)
    h = np.swapaxes(future, 1, 2) @ past / j
    u = leading_svd(h, ORDER)[0]
    assert _gap(z, eigvals_or_nan(block_shift_matrix(u, outputs))) < 1e-10
    # our ssi-cov's covariances use every product at each lag: a different estimate (how near,
    # over realisations, is tested on the committed results/peers-ambient)
    ours = estimate_ambient(y, C, ORDER, ("ssi-cov",), references, lags, "svd")["ssi-cov"]
    assert _gap(z, ours.poles) > 1e-9


@pytest.mark.parametrize("outputs", [1, 3])
def test_oma_python_is_ssi_cov_on_its_windowed_mean_removed_correlations(outputs):
    y, dt = _records(outputs)
    z = _call("oma-python-covssi", y, dt)
    lags = 2 * C + 1
    window = np.exp(-peers.OMA_PYTHON_DECAY * dt * np.arange(lags + 1))[:, None, None]
    corr = correlations(y - y.mean(axis=1, keepdims=True), lags) * window
    ours = from_correlations(corr, C, ORDER, ("ssi-cov",), "svd")["ssi-cov"]
    assert _gap(z, ours.poles) < 2e-5


def test_rebuilt_poles_are_the_poles():
    z = np.array([0.9 * np.exp(0.3j), 0.9 * np.exp(-0.3j), 0.8 * np.exp(-1.1j),
                  0.8 * np.exp(1.1j), 0.5, -0.4])
    s = np.log(z) / 0.2
    f, zeta = np.abs(s) / (2 * np.pi), -s.real / np.abs(s)
    got = peers._rebuilt_poles(f, zeta, 0.2)
    assert _gap(got, z) < 1e-14
    assert (got[4:].imag == 0).all()  # not oscillatory poles at the Nyquist frequency
    assert np.isnan(peers._rebuilt_poles(np.array([0.0, 1.0]), np.array([0.0, 0.1]), 0.2)[0])
    # koma's continuous poles back to discrete ones: a negative real eigenvalue stays real
    back = peers._discrete(np.log(z.astype(complex)) / 0.2, 0.2)
    assert _gap(back, z) < 1e-14 and back[5].imag == 0


@pytest.mark.parametrize("name", AMBIENT)
def test_batch_contract(name):
    y, dt = _records(1, records=4)
    y[1] = 0.0
    y[2, 10, 0] = np.nan
    kept = y.copy()
    z = _call(name, y, dt)
    assert z.shape == (4, ORDER) and z.dtype == complex
    assert np.isfinite(z[[0, 3]]).all() and np.isnan(z[2]).all()
    # the all-zero record has no oscillatory pole: NaN, or poles that pair with no mode
    assert not (np.isfinite(z[1]) & (z[1].imag > 0)).any()
    np.testing.assert_array_equal(y, kept)
    np.testing.assert_array_equal(_call(name, y[[3]], dt), z[[3]])
    assert _call(name, y[:0], dt).shape == (0, ORDER)


@pytest.mark.parametrize("name", AMBIENT)
def test_silent_and_leaves_the_process_as_it_was(name, capfd):
    y, dt = _records(1, records=2)
    y[1] = 0.0
    _call(name, y[:1], dt)  # first use: its imports are out of the record
    capfd.readouterr()
    state = (np.geterr(), logging.getLogger("matplotlib").level,
             logging.getLogger("pyoma2").level)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _call(name, y, dt)
    assert capfd.readouterr() == ("", "")
    assert [str(w.message) for w in caught] == []
    assert (np.geterr(), logging.getLogger("matplotlib").level,
            logging.getLogger("pyoma2").level) == state
    if name == "oma-python-covssi":
        import torch

        threads = torch.get_num_threads()
        _call(name, y[:1], dt)
        assert torch.get_num_threads() == threads


def test_pyoma2_import_leaves_numpys_error_state_and_matplotlibs_logger(tmp_path):
    pytest.importorskip("pyoma2", reason="pyoma2 is not installed")
    import subprocess
    import sys

    code = ("import logging, numpy as np\n"
            "from bench import peers\n"
            "before = np.geterr(), logging.getLogger('matplotlib').level\n"
            "peers.pyoma2_ssi_dat(np.random.default_rng(0).standard_normal((1, 300, 1)),"
            " columns=5, order=2, dt=0.1, lags=11, references=None)\n"
            "print((np.geterr(), logging.getLogger('matplotlib').level) == before)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (out.stdout.strip(), out.stderr) == ("True", "")


@pytest.mark.parametrize("name", AMBIENT)
@pytest.mark.parametrize(("kwargs", "needle"), [
    (dict(y=np.zeros((2, 300))), "must be (R, N, outputs)"),
    (dict(lags=2 * C), f"lags={2 * C}: "),
    (dict(columns=C + 0.0), "columns=12.0: must be an integer"),
    (dict(order=0), "order=0"),
    (dict(order=40), "columns = 12"),
    (dict(dt=0.0), "dt=0.0"),
    (dict(references=(0, 0)), "references = (0, 0)"),
    (dict(y=np.zeros((2, 20, 1))), "at most samples - 1 = 19"),
])
def test_bad_arguments_are_named(name, kwargs, needle):
    # checked before the peer is imported: these run whether or not it is installed
    args = dict(y=np.zeros((2, 300, 1)), columns=C, order=ORDER, dt=0.2, lags=2 * C + 1,
                references=None) | kwargs
    y = args.pop("y")
    with pytest.raises(ValueError) as info:
        peers.PEERS[name].estimate(y, **args)
    assert needle in str(info.value)


@pytest.mark.parametrize("name", ["koma-covssi", "oma-python-covssi"])
def test_every_output_a_reference(name):
    with pytest.raises(ValueError, match=r"references=\(0,\) .* takes every one of the 2 outputs"):
        peers.PEERS[name].estimate(np.zeros((1, 300, 2)), columns=C, order=ORDER, dt=0.2,
                                   lags=2 * C + 1, references=(0,))


def test_registry_declares_them_ambient_and_names_the_extra(monkeypatch):
    from bench import methods

    for name in AMBIENT:
        if peers.available(name):
            m = methods.resolve(name)
            assert m.excitations == ("ambient",) and m.kind == "peer"
            assert m.version and peers.PEERS[name].pypi in m.summary
    monkeypatch.setattr(peers, "available", lambda name: False)
    with pytest.raises(methods.MethodError,
                       match=r"'oma-python-covssi' needs oma-python and torch: pip install "
                             r"'mstd-bench\[oma-peers\]'"):
        methods.resolve("oma-python-covssi")
    with pytest.raises(methods.MethodError, match=r"needs pyoma-2: pip install 'mstd-bench\[peers\]'"):
        methods.resolve("pyoma2-ssi-dat")


def test_a_study_the_peers_cannot_run_is_a_config_error():
    """Caught when the config is read (exit 2, before any work), not by the run."""
    _peer("pyoma2-ssi-dat")
    from bench.config import ConfigError, parse_config

    doc = {"name": "x",
           "signal": {"excitation": "ambient", "samples": 2000, "dt": 0.2,
                      "modes": [{"frequency": 1.0, "damping": 0.02}]},
           "sweep": {"columns": [20], "snr_db": [10.0], "realisations": 2, "seed": 1},
           "estimate": {"methods": ["ssi-cov", "pyoma2-ssi-dat"], "order": 2,
                        "reference": "ssi-cov"}}
    parse_config(doc)
    doc["estimate"]["lags"] = 60
    with pytest.raises(ConfigError, match=r"sweep.columns = 20: lags=60: pyoma2-ssi-dat takes "
                                          r"square block matrices of c \+ 1 = 21"):
        parse_config(doc)
