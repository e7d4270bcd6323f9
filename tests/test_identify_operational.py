"""Ambient and forced records in `identify` (bench.identification.operational).

Oracles: the kernels' NExT-ERA/MSTD, SSI-cov and SSI-dat on the same correlations (1e-9), the
model's theoretical covariance sequence (the stochastic model's fit, 1e-9), noise-free exact
recovery from a hammer test, a base-excited record and the benchmark's MIMO model through OKID
(1e-9), the impulse-response bound as the forced bound's closed form for a unit impulse, and a
Monte Carlo spread against the bootstrap and the bound.
"""

import dataclasses
import json
import warnings

import numpy as np
import pytest
import scipy.linalg as sl

import bench
from bench.api import IdentifyWarning
from bench.cli import app
from bench.crb import residue_crb
from bench.identification import operational as op
from bench.identification.shapes import mac, normalised_shape
from bench.kernels import continuous_poles
from bench.kernels.ambient import correlations, from_correlations, ssi_dat
from bench.kernels.statespace import covariance_sequence, modal_model, noise_variance
from bench.signals import Mode, SignalModel, ambient_records

from .helpers import mimo_signal, note_signal, runner

TWO = SignalModel((Mode(1.0, 1.0, 0.02), Mode(1.0, 1.2, 0.02)), 0.2, 3000, excitation="ambient")
FRAME_SHAPES = ((1.0, 0.5, -0.4), (0.3, -1.0, 0.8))
FRAME = SignalModel(tuple(Mode(1.0, w, z, s) for (w, z), s in
                          zip(((1.0, 0.02), (1.7, 0.03)), FRAME_SHAPES, strict=True)),
                    0.2, 3000, outputs=3, excitation="ambient")


def ambient(sig, snr, k, seed=11):
    """Realisation ``k`` of the benchmark's ambient record of ``sig`` at ``snr`` dB."""
    nv = noise_variance(sig.modal_model(), snr)
    return ambient_records(sig, seed, [k], np.sqrt(nv)[None])[0, 0]


@pytest.fixture(scope="module")
def two():
    return ambient(TWO, 20.0, 0)


@pytest.fixture(scope="module")
def frame():
    return ambient(FRAME, 30.0, 0)


def upper(z, dt):
    """Continuous poles of the upper half plane, by frequency."""
    s = continuous_poles(np.asarray(z), dt)
    s = s[np.isfinite(s) & (s.imag > 0)]
    return s[np.argsort(np.abs(s))]


# ------------------------------------------------------------------ ambient: the kernels' poles


@pytest.mark.parametrize("method", ["era", "mstd", "ssi-cov", "ssi-dat"])
@pytest.mark.parametrize("which", ["one channel", "three channels, one reference",
                                   "three channels, two references"])
def test_ambient_poles_are_the_kernels_on_the_same_correlations(two, frame, method, which):
    y, refs = {"one channel": (two, None), "three channels, one reference": (frame, [0]),
               "three channels, two references": (frame, [2, 0])}[which]
    c, lags = 30, 61
    r = bench.identify(y, dt=0.2, axis=0, channel_axis=1, excitation="ambient", method=method,
                       order=4, columns=c, lags=lags, references=refs)
    x = y - y.mean(axis=0)
    if method == "ssi-dat":
        z = ssi_dat(x, c, 4, refs, lags).poles
    else:
        name = {"era": "next-era", "mstd": "next-mstd"}.get(method, method)
        z = from_correlations(correlations(x, lags, refs), c, 4, (name,))[name].poles
    np.testing.assert_allclose(r.poles, upper(z, 0.2), rtol=1e-9)
    assert r.settings.method == {"era": "next-era", "mstd": "next-mstd"}.get(method, method)


def test_on_one_channel_ssi_cov_is_next_mstd(two):
    """The square correlation Hankel matrix of one channel is symmetric: Kung's left subspace
    and MSTD's right one coincide."""
    a, b = (bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4,
                           method=m) for m in ("mstd", "ssi-cov"))
    np.testing.assert_allclose(a.poles, b.poles, rtol=1e-12)


def test_default_columns_and_lags_follow_the_documented_rule(two, frame):
    r = bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4)
    assert (r.columns, r.settings.lags) == (100, 201)  # N // 30 = 100, L = 2c + 1
    assert op.ambient_columns(100_000, 4, 1, 1, "next-mstd") == 120
    assert op.ambient_columns(500, 4, 1, 1, "next-mstd") == 20
    assert op.ambient_columns(500, 60, 3, 2, "ssi-cov") == 30  # c min(p, r) >= n
    assert op.ambient_columns(500, 60, 1, 1, "next-era") == 60


def test_an_ambient_frame_gives_its_modes_and_shapes(frame):
    r = bench.identify(frame, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4,
                       channel_names=["a", "b", "c"])
    # within 4 standard deviations of Au's uncertainty law (high SNR, one mode)
    from bench.crb_ambient import au_uncertainty

    cov_d, cov_f = au_uncertainty(FRAME.damping, FRAME.frequency_hz, 3000 * 0.2)
    assert np.all(np.abs(r.frequency_hz / FRAME.frequency_hz - 1) < 4 * cov_f)
    assert np.all(np.abs(r.damping / FRAME.damping - 1) < 4 * cov_d)
    true = normalised_shape(np.array(FRAME_SHAPES, complex))
    for m in range(2):
        assert mac(r.shapes[m], true[m])[0, 0] > 0.995
        assert r.mpc[m] > 0.99
    by_name = bench.identify(frame, dt=0.2, axis=0, channel_axis=1, excitation="ambient",
                             order=4, channel_names=["a", "b", "c"], references=["c", "a"])
    by_index = bench.identify(frame, dt=0.2, axis=0, channel_axis=1, excitation="ambient",
                              order=4, references=[2, 0])
    np.testing.assert_array_equal(by_name.poles, by_index.poles)
    assert by_name.records[0].sequence["references"] == [2, 0]


def test_the_stochastic_model_refits_the_theoretical_correlations_exactly():
    w, z, dt = np.array([1.0, 1.7]), np.array([0.02, 0.03]), 0.2
    phi = np.array(FRAME_SHAPES).T  # (p, m)
    true = modal_model(w, z, dt, phi, np.eye(2), [2.0, 0.5])
    noise = np.array([0.3, 0.1, 0.2])
    refs, lags = [0, 2], 60
    seq = covariance_sequence(true, lags, noise)
    s = -z * w + 1j * w * np.sqrt(1 - z**2)
    shapes = normalised_shape(phi.T.astype(complex))
    model, noise_var, keep = op.stochastic_model(seq[:, :, refs], np.diag(seq[0]), refs, s,
                                                 shapes, dt)
    assert keep.all()
    np.testing.assert_allclose(covariance_sequence(model, lags, noise_var), seq, rtol=1e-9,
                               atol=1e-12 * np.abs(seq).max())
    np.testing.assert_allclose(noise_var, noise, rtol=1e-9)


# ------------------------------------------------------------------ ambient: uncertainty


@pytest.fixture(scope="module")
def ambient_unc(two):
    return bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4,
                          uncertainty=6, seed=5)


def test_the_ambient_bootstrap_is_reproducible_and_stands_beside_the_stationary_bound(
        two, ambient_unc):
    from bench.crb_ambient import ambient_crb

    u = ambient_unc.uncertainty
    assert (u["failures"] == 0).all()
    assert np.all(u["damping_std"] > 0) and np.all(u["damping_crb"] > 0)
    assert np.all(u["damping_ci_low"] < ambient_unc.damping)
    assert np.all(ambient_unc.damping < u["damping_ci_high"])
    again = bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4,
                           uncertainty=6, seed=5)
    np.testing.assert_array_equal(again.uncertainty["damping_std"], u["damping_std"])
    other = bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4,
                           uncertainty=6, seed=6)
    assert not np.array_equal(other.uncertainty["damping_std"], u["damping_std"])
    # the bound is the exact stationary one of the identified stochastic model
    x = two - two.mean(axis=0)
    ys, _ = op._scale(x)
    model, nv, _ = op.stochastic_model(correlations(ys, 201), np.mean(ys * ys, axis=0), (0,),
                                       ambient_unc.poles, ambient_unc.shapes, 0.2)
    np.testing.assert_allclose(ambient_crb(model, nv, 3000).damping, u["damping_crb"],
                               rtol=1e-12)
    # the bootstrap's noise model is in the document
    doc = ambient_unc.to_dict()["records"][0]["bootstrap"]
    assert doc["model"] == "ambient" and len(doc["intensity"]) == 2
    # in the record's units, whatever its scale (a power of 2 apart: exactly)
    big = bench.identify(two * 2.0**40, dt=0.2, axis=0, channel_axis=1, excitation="ambient",
                         order=4, uncertainty=6, seed=5).to_dict()["records"][0]["bootstrap"]
    np.testing.assert_array_equal(np.array(big["intensity"]), np.array(doc["intensity"]) * 2.0**80)
    assert big["noise_var"]["ch1"] == doc["noise_var"]["ch1"] * 2.0**80


def test_the_bootstrap_records_are_the_benchmarks_ambient_records_of_the_model():
    """Record k of the bootstrap is bench.signals' ambient record k of the identified model."""
    from bench.kernels.statespace import discrete, simulate
    from bench.signals import standard_noise, state_draws

    model = TWO.modal_model()
    nv = noise_variance(model, 20.0)
    a, e = state_draws(3, [4], 500, model.order), standard_noise(3, [4], 500, (1,))
    mine = simulate(model, a[0], e[0], nv, discrete(model))
    small = SignalModel(TWO.modes, 0.2, 500, excitation="ambient")
    np.testing.assert_array_equal(mine, ambient_records(small, 3, [4], np.sqrt(nv)[None])[0, 0])


# ------------------------------------------------------------------ the trap of an ambient record


def test_a_raw_ambient_record_identified_as_a_free_decay_is_warned_about(two):
    with pytest.warns(IdentifyWarning, match="--excitation ambient"):
        bench.identify(two[:, 0], dt=0.2, order=4)
    sig = note_signal(samples=400)
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentifyWarning)
        bench.identify(sig.clean(), dt=sig.dt, order=4)  # a free decay: no warning


def test_a_lightly_damped_free_decay_that_barely_decays_is_not_called_stationary():
    # 0.1 % and 0.06 % damping over 10 s: the last quarter's RMS is 0.91 of the first's, but
    # the two modes explain the record to 1e-4 of its RMS (a raw ambient record: 0.8 or more)
    t = np.arange(1000) * 0.01
    w = 2 * np.pi * 2.0
    y = np.exp(-0.001 * w * t) * (np.cos(w * t) + 0.5 * np.cos(2 * np.pi * 3.3 * t))
    y += 1e-4 * np.random.default_rng(5).standard_normal(len(t))
    with warnings.catch_warnings():
        warnings.simplefilter("error", IdentifyWarning)
        r = bench.identify(y, dt=0.01, order=4)
    np.testing.assert_allclose(r.damping, [0.001, 0.001 * 2.0 / 3.3], rtol=1e-3)


# ------------------------------------------------------------------ the command, ambient


@pytest.fixture(scope="module")
def frame_csv(frame, tmp_path_factory):
    path = tmp_path_factory.mktemp("amb") / "frame.csv"
    np.savetxt(path, frame, delimiter=",", header="a,b,c", comments="")
    return path


def test_the_command_identifies_an_ambient_record_and_draws_its_spectrum(frame_csv, tmp_path):
    png = tmp_path / "stab.png"
    res = runner.invoke(app, ["identify", str(frame_csv), "--dt", "0.2", "--excitation",
                              "ambient", "--references", "a,3", "--orders", "2:8:2",
                              "--format", "json", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["excitation"] == "ambient" and doc["method"] == "next-mstd"
    assert doc["sequence"]["references"] == ["a", "c"] and doc["sequence"]["lags"] == 201
    assert png.stat().st_size > 0
    text = runner.invoke(app, ["identify", str(frame_csv), "--dt", "0.2", "--excitation",
                               "ambient", "--method", "ssi-cov", "--order", "4"])
    assert text.exit_code == 0, text.output
    assert "SSI-COV on the correlation functions (lags 1..201) with reference(s) a, b, c" \
        in text.output
    text = runner.invoke(app, ["identify", str(frame_csv), "--dt", "0.2", "--excitation",
                               "ambient", "--method", "ssi-dat", "--order", "4"])
    assert text.exit_code == 0, text.output
    assert "SSI-DAT on the records' block Hankel matrix (lags 1..201) with reference(s) a, b, " \
        "c" in text.output


def test_the_figure_draws_the_first_singular_value_of_the_psd_matrix(frame):
    from bench.cli.identify import _identify_figure
    from bench.kernels.spectral import spectral_matrix, spectral_singular_values

    r = bench.identify(frame, dt=0.2, axis=0, channel_axis=1, excitation="ambient",
                       orders=range(2, 9, 2))
    fig = _identify_figure(r, ["a", "b", "c"], False)
    x = frame - frame.mean(axis=0)
    f, g = spectral_matrix(x, 0.2, segment=256)
    first = spectral_singular_values(g)[:, 0]
    drawn = [ln for ax in fig.axes for ln in ax.get_lines()
             if len(ln.get_ydata()) == len(first)]
    assert len(drawn) == 1
    np.testing.assert_allclose(drawn[0].get_xdata(), f)
    np.testing.assert_allclose(drawn[0].get_ydata(), first, rtol=1e-12)


# ------------------------------------------------------------------ forced records


def modal_system(freq_hz, zeta, phi, dt, inputs=1, feed=None):
    """A discrete modal system (ZOH of the continuous one): (Ad, Bd, C, D)."""
    w = 2 * np.pi * np.asarray(freq_hz)
    m_count, n = len(w), 2 * len(w)
    a = np.zeros((n, n))
    b = np.zeros((n, inputs))
    c = np.zeros((phi.shape[0], n))
    for m in range(m_count):
        a[2 * m, 2 * m + 1] = 1
        a[2 * m + 1, 2 * m], a[2 * m + 1, 2 * m + 1] = -w[m] ** 2, -2 * zeta[m] * w[m]
        b[2 * m + 1] = 1.0 + 0.5 * np.arange(inputs) * (-1) ** m
        c[:, 2 * m] = phi[:, m] * w[m] ** 2
    big = sl.expm(np.block([[a, b], [np.zeros((inputs, n + inputs))]]) * dt)
    d = np.zeros((phi.shape[0], inputs)) if feed is None else feed
    return big[:n, :n], big[:n, n:], c, d


def respond(system, u, x0=None):
    ad, bd, c, d = system
    x = np.zeros(ad.shape[0]) if x0 is None else x0
    out = np.empty((len(u), c.shape[0]))
    for k in range(len(u)):
        out[k] = c @ x + d @ u[k]
        x = ad @ x + bd @ u[k]
    return out


HAMMER_F, HAMMER_Z = np.array([3.0, 7.5]), np.array([0.02, 0.015])
HAMMER_PHI = np.array([[1.0, 0.6], [0.5, -0.9]])


@pytest.fixture(scope="module")
def hammer():
    dt, n_samp = 0.01, 2000
    system = modal_system(HAMMER_F, HAMMER_Z, HAMMER_PHI, dt)
    u = np.zeros((n_samp, 1))
    u[100:106, 0] = np.sin(np.pi * np.arange(6) / 6)  # a half-sine hammer pulse
    return dt, u, respond(system, u)


@pytest.mark.parametrize("method", ["era", "mstd"])
def test_a_noise_free_hammer_test_is_recovered_exactly_through_okid(hammer, method):
    dt, u, y = hammer
    rec = np.column_stack([y[:, 0], u[:, 0], y[:, 1]])  # the force channel in the middle
    r = bench.identify(rec, dt=dt, axis=0, channel_axis=1, inputs=["force"], order=4,
                       method=method, channel_names=["a", "force", "b"])
    np.testing.assert_allclose(r.frequency_hz, HAMMER_F, rtol=1e-9)
    np.testing.assert_allclose(r.damping, HAMMER_Z, rtol=1e-9)
    assert r.channel_names == ("a", "b")
    true = normalised_shape(HAMMER_PHI.T.astype(complex))
    for m in range(2):
        assert mac(r.shapes[m], true[m])[0, 0] == pytest.approx(1.0, abs=1e-12)


def test_fir_markov_parameters_of_a_hammer_test_from_rest(hammer):
    dt, u, y = hammer
    r = bench.identify(np.column_stack([u, y]), dt=dt, axis=0, channel_axis=1, inputs=0,
                       order=4, markov="fir", lags=900)
    # FIR truncates the response at 900 samples (exp(-zeta w 9 s) ~ 3e-2 of mode 1 left)
    np.testing.assert_allclose(r.frequency_hz, HAMMER_F, rtol=2e-4)
    np.testing.assert_allclose(r.damping, HAMMER_Z, rtol=2e-2)


def test_the_forced_bound_of_a_unit_impulse_is_the_impulse_response_bound():
    s = np.array([-0.05 + 2.0j, -0.03 + 3.1j])
    c = np.array([[1.0 + 0.3j, -0.4 + 0.2j], [0.6 - 0.1j, 0.8 + 0.5j]])
    u = np.zeros((300, 1))
    u[0] = 1.0
    sigma = np.array([0.05, 0.02])
    got = op.forced_crb(s, c, u, sigma, 0.1)
    want = residue_crb(s, c, sigma, 0.1, 299)
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_a_noisy_hammer_test_stays_within_its_bound_and_its_bootstrap_measures_its_spread(hammer):
    dt, u, y = hammer
    sigma = 0.02 * y.std(axis=0)
    est, first = [], None
    for k in range(12):
        noisy = y + sigma * np.random.default_rng([7, k]).standard_normal(y.shape)
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            r = bench.identify(np.column_stack([u, noisy]), dt=dt, axis=0, channel_axis=1,
                               inputs=[0], order=4, uncertainty=16 if k == 0 else 0)
        if k == 0:
            # OKID-MSTD is 3 to 6 times the bound here: the estimator-limited flags and their
            # warning say so
            limited = [w for w in seen if "the estimator, not the data" in str(w.message)]
            flags = np.r_[r.uncertainty["frequency_estimator_limited"],
                          r.uncertainty["damping_estimator_limited"]]
            assert flags.any() and len(limited) == 1
        first = first or r
        est.append(np.r_[r.frequency_hz, r.damping])
    spread = np.std(est, axis=0, ddof=1)
    u0 = first.uncertainty
    bound = np.r_[u0["frequency_crb"], u0["damping_crb"]]
    boot = np.r_[u0["frequency_std"], u0["damping_std"]]
    assert np.all(spread > 0.7 * bound)  # no estimator beats the bound (12 records: +-30 %)
    assert np.all((boot > spread / 2.5) & (boot < spread * 2.5))
    assert np.all(np.abs(np.mean(est, axis=0) - np.r_[HAMMER_F, HAMMER_Z]) < 4 * spread)


def test_an_unstable_okid_observer_is_one_message_naming_the_estimator(hammer, tmp_path,
                                                                      monkeypatch):
    """Markov parameters growing without bound (OKID's observer unstable, as on a measured
    hammer test's long noisy tail) are refused, naming the estimator and the way out."""
    dt, u, y = hammer

    def growing(u, y, settings):
        k = np.arange(settings.lags)[:, None, None]
        return np.broadcast_to(1.1**k, (settings.lags, y.shape[1], u.shape[1])).copy()

    monkeypatch.setattr(op, "markov_parameters", growing)
    with pytest.raises(ValueError, match="OKID's observer fitted to this record is unstable") \
            as info:
        bench.identify(np.column_stack([u, y]), dt=dt, axis=0, channel_axis=1, inputs=[0],
                       order=4)
    assert info.value.name == "markov"
    path = tmp_path / "hit.csv"
    np.savetxt(path, np.column_stack([u, y]), delimiter=",", header="F,a,b", comments="")
    res = runner.invoke(app, ["identify", str(path), "--dt", str(dt), "--input", "F",
                              "--order", "4"])
    assert res.exit_code == 2 and "--markov 'okid': OKID's observer fitted to this record " \
        "is unstable" in res.output and "--markov fir" in res.output, res.output
    assert op._growth(np.ones((40, 1, 1))) == 1.0


def test_a_base_excited_record_from_an_unknown_state_is_recovered_exactly():
    dt = 0.02
    phi = np.array([[1.0, 0.7], [0.4, -1.0], [0.8, 0.3]])
    system = modal_system([1.5, 4.0], [0.03, 0.02], phi, dt, feed=np.array([[1.0], [1.0],
                                                                             [1.0]]))
    rng = np.random.default_rng(2)
    u = rng.standard_normal((1500, 1))  # the base acceleration, broadband
    y = respond(system, u, x0=rng.standard_normal(4))  # the record starts in motion
    r = bench.identify(np.column_stack([u, y]), dt=dt, axis=0, channel_axis=1, inputs=[0],
                       order=4)
    np.testing.assert_allclose(r.frequency_hz, [1.5, 4.0], rtol=1e-9)
    np.testing.assert_allclose(r.damping, [0.03, 0.02], rtol=1e-9)
    np.testing.assert_allclose(r.records[0].sequence["feedthrough"], [[1.0]] * 3, rtol=1e-8)


def test_the_benchmarks_mimo_model_is_identified_from_two_measured_inputs():
    n_samp = 600
    sig = dataclasses.replace(mimo_signal(), samples=n_samp)
    h = sig.clean()  # (N, p, q): Y_k = C A^k B, the Markov parameters h_{k+1}
    rng = np.random.default_rng(4)
    u = rng.standard_normal((n_samp, 2))
    y = np.zeros((n_samp, 2))
    for o in range(2):
        for i in range(2):
            y[1:, o] += np.convolve(u[:, i], h[:, o, i])[:n_samp - 1]
    r = bench.identify(np.column_stack([u, y]), dt=sig.dt, axis=0, channel_axis=1,
                       inputs=[0, 1], order=4)
    np.testing.assert_allclose(r.frequency_hz * 2 * np.pi, sig.omega, rtol=1e-8)
    np.testing.assert_allclose(r.damping, sig.damping, rtol=1e-7)
    true = normalised_shape(np.array([m.shape for m in sig.modes], complex))
    for m in range(2):
        assert mac(r.shapes[m], true[m])[0, 0] == pytest.approx(1.0, abs=1e-9)


def test_the_command_identifies_a_hammer_test_by_its_force_channel(hammer, tmp_path):
    dt, u, y = hammer
    path = tmp_path / "hammer.csv"
    np.savetxt(path, np.column_stack([np.arange(len(u)) * dt, y[:, 0], u[:, 0], y[:, 1]]),
               delimiter=",", header="time,a,force,b", comments="")
    res = runner.invoke(app, ["identify", str(path), "--input", "force", "--order", "4",
                              "--format", "json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["channels"] == ["a", "b"] and doc["sequence"]["inputs"] == ["force"]
    freq = [m["frequency_hz"] for m in doc["records"][0]["modes"]]
    np.testing.assert_allclose(freq, HAMMER_F, rtol=1e-9)
    by_number = runner.invoke(app, ["identify", str(path), "--input", "2", "--order", "4",
                                    "--format", "json"])
    assert json.loads(by_number.stdout)["records"] == doc["records"]


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(("kwargs", "name", "needle"), [
    ({"excitation": "wind"}, "excitation", "must be 'impulse' or 'ambient'"),
    ({"excitation": "ambient", "method": "ls"}, "method", "ambient records are identified by"),
    ({"method": "ssi-cov"}, "method", "takes ambient records"),
    ({"excitation": "ambient", "references": ["z"]}, "references", "no channel is named 'z'"),
    ({"excitation": "ambient", "references": [0, 0]}, "references", "named twice"),
    ({"excitation": "ambient", "references": [5]}, "references", "not in 0 .. 2"),
    ({"excitation": "ambient", "references": []}, "references", "names no channel"),
    ({"excitation": "ambient", "lags": 5000}, "lags", "at most samples - 1"),
    ({"excitation": "ambient", "lags": 0}, "lags", ">= 1"),
    ({"excitation": "ambient", "columns": 200, "lags": 100}, "columns", "columns"),
    ({"excitation": "ambient", "inputs": [0]}, "inputs", "no measured input"),
    ({"excitation": "ambient", "markov": "fir"}, "markov", "measured input"),
    ({"references": [0]}, "references", "only for excitation='ambient'"),
    ({"lags": 40}, "lags", "only for ambient records or records with a measured input"),
    ({"inputs": [0, 1, 2]}, "inputs", "at least one must be an output"),
    ({"inputs": ["x"]}, "inputs", "no channel is named 'x'"),
    ({"inputs": [0.5]}, "inputs", "must be a channel"),
    ({"inputs": [0], "markov": "arx"}, "markov", "must be 'okid' or 'fir'"),
    ({"inputs": [0], "markov": "fir", "observer": 5}, "observer", "only with markov='okid'"),
    ({"inputs": [0], "method": "ls"}, "method", "era or mstd"),
    ({"inputs": [0], "observer": 2000}, "observer", "too few samples"),
    ({"inputs": [0], "lags": 1}, "lags", "at least 2 Markov parameters"),
    ({"inputs": [0], "lags": 10**8}, "lags", "at most samples = 3,000 Markov parameters"),
])
def test_bad_ambient_and_forced_arguments_are_one_message(frame, kwargs, name, needle):
    with pytest.raises(ValueError, match=needle) as info:
        bench.identify(frame, dt=0.2, axis=0, channel_axis=1, order=4, **kwargs)
    assert info.value.name == name


@pytest.mark.parametrize(("args", "needle"), [
    (["--excitation", "wind"], "--excitation"),
    (["--excitation", "ambient", "--references", "z"],
     "--references 'z': no channel is named 'z' (the channels: a, b, c"),
    (["--excitation", "ambient", "--references", "9"], "--references '9': channel number 9"),
    (["--excitation", "ambient", "--references", "a,a"],
     "--references 'a,a': channel a is named twice"),
    (["--excitation", "ambient", "--lags", "5000"], "--lags 5000: at most samples - 1"),
    (["--excitation", "ambient", "--input", "a"], "--input 'a': an ambient record has no"),
    (["--excitation", "ambient", "--method", "ls"], "--method 'ls'"),
    (["--method", "ssi-dat"], "takes ambient records"),
    (["--references", "a"], "--references 'a': only for excitation='ambient'"),
    (["--lags", "40"], "--lags 40: only for ambient records"),
    (["--input", "a,b,c"], "--input 'a,b,c': names every channel"),
    (["--input", "q"], "--input 'q': no channel is named 'q'"),
    (["--input", "a", "--markov", "arx"], "--markov"),
    (["--input", "a", "--markov", "fir", "--observer", "4"], "--observer 4: OKID's observer"),
    (["--input", "a", "--observer", "5000"], "--observer 5000"),
    (["--input", "a", "--lags", "100000000"], "--lags 100000000: at most samples = 3,000"),
    (["--input", "a", "--per-channel"], "--per-channel: a record with --input"),
])
def test_bad_ambient_and_forced_options_exit_2_with_one_message(frame_csv, tmp_path, args,
                                                                needle):
    png = tmp_path / "out.png"
    res = runner.invoke(app, ["identify", str(frame_csv), "--dt", "0.2", "--order", "4",
                              "--plot", str(png), *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output, res.output
    assert not png.exists()


def test_the_ambient_coverage_counts_what_the_ambient_intervals_hold():
    from bench.coverage import Scenario, coverage_table

    sig = SignalModel((Mode(1.0, 1.0, 0.03),), 0.2, 600, excitation="ambient")
    table = coverage_table([Scenario("one", sig, 20.0, order=2)], records=3, replicates=4,
                           seed=7)
    hits = np.zeros(2)
    sigma = sig.noise_sigma(20.0)[None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentifyWarning)
        for k in range(3):
            y = ambient_records(sig, 7, [k], sigma)[0, 0]
            u = bench.identify(y, dt=0.2, order=2, axis=0, channel_axis=1,
                               excitation="ambient", uncertainty=4, seed=8 + k).uncertainty
            hits += [u["frequency_ci_low"][0] <= sig.frequency_hz[0] <= u["frequency_ci_high"][0],
                     u["damping_ci_low"][0] <= 0.03 <= u["damping_ci_high"][0]]
    np.testing.assert_allclose(table.coverage.to_numpy(), hits / 3)
    assert list(table.records) == [3, 3]


def test_an_ambient_record_near_the_float_range_gives_the_same_modes(two):
    """The correlations square the record: it is scaled by a power of 2 first (exactly), and
    the results come back in its units, inf where beyond the float range (2.0**k overflowed)."""
    base = bench.identify(two, dt=0.2, axis=0, channel_axis=1, excitation="ambient", order=4)
    for k in (600, -600):
        r = bench.identify(two * 2.0**k, dt=0.2, axis=0, channel_axis=1, excitation="ambient",
                           order=4)
        np.testing.assert_array_equal(r.poles, base.poles)
        np.testing.assert_array_equal(r.noise_sigma, base.noise_sigma * 2.0**k)


def test_a_record_too_short_for_the_order_at_the_default_lags_is_named_as_the_record():
    y = np.random.default_rng(1).standard_normal(300)
    with pytest.raises(ValueError, match="300 samples of 1 channel") as info:
        bench.identify(y, dt=0.1, excitation="ambient", orders=range(2, 202, 2))
    assert info.value.name == "y"


def test_an_all_zero_channel_leaves_every_mode_its_energy(frame):
    # a dead sensor: its residue and its noise are both zero; it adds nothing to a mode's
    # energy instead of 0 / 0 (NaN for every mode), ambient and free decay alike
    dead = frame.copy()
    dead[:, 1] = 0.0
    live = frame[:, [0, 2]]
    for kw in ({"excitation": "ambient", "columns": 30}, {}):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentifyWarning)
            r = bench.identify(dead, dt=0.2, axis=0, channel_axis=1, order=4, **kw)
            ref = bench.identify(live, dt=0.2, axis=0, channel_axis=1, order=4, **kw)
        assert np.isfinite(r.energy).all(), (kw, r.energy)
        if not kw:  # the free-decay fit is per channel: the dead one changes nothing else
            np.testing.assert_allclose(r.energy, ref.energy, rtol=1e-9)
