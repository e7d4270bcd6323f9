"""Each physical mode of a diagram reported from its own cluster, and estimator-limited intervals."""

import warnings

import numpy as np
import pytest

import bench
from bench.identification.reporting import median_index, median_pole_rows

DT, N = 0.01, 6000


def _damped(f, zeta, a=1.0):
    t = np.arange(N) * DT
    w = 2 * np.pi * f
    return a * np.exp(-zeta * w * t) * np.sin(w * np.sqrt(1 - zeta**2) * t)


@pytest.fixture(scope="module")
def split_record():
    """A strong 6.62 Hz mode whose damping grows with amplitude (0.3 % at small amplitude,
    zeta = 0.003 (1 + 0.2 a)) beside two weak modes near the noise: the weak modes first stand
    out at order 20, where the strong mode's pole has split into two stable tracks (0.30 % and
    0.64 %) and the lowest order holding every mode reads the wrong one."""
    w = 2 * np.pi * 6.62
    env, e = np.empty(N), 1.0
    for k in range(N):
        env[k] = e
        e *= np.exp(-0.003 * (1 + 0.2 * e) * w * DT)
    y = env * np.sin(w * np.arange(N) * DT)
    y = y + _damped(2.1, 0.01, 2.0e-4) + _damped(11.3, 0.012, 2.0e-4)
    return y + 1e-4 * np.random.default_rng(0).standard_normal(N)


def test_a_strong_mode_is_reported_from_its_cluster_not_at_the_order_weak_modes_need(split_record):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = bench.identify(split_record, dt=DT, orders=range(2, 42, 2))
        fixed = bench.identify(split_record, dt=DT, orders=range(2, 42, 2), order=r.order)
    assert r.order == 20 and len(r.frequency_hz) == 3
    strong = int(np.argmin(np.abs(r.frequency_hz - 6.62)))
    # one order for all (the old report) reads the split pole
    assert fixed.damping[strong] > 0.006
    # its own cluster's median pole is the small-amplitude damping (log decrement 0.30 %)
    assert abs(r.damping[strong] - 0.003) < 2e-5
    st = r.records[0].stabilisation
    held = (st.mode == strong + 1)
    k = np.flatnonzero(held & (st.order == r.mode_order[strong]))[0]
    assert r.damping[strong] == pytest.approx(st.damping[k], rel=1e-9)
    assert st.damping[held][st.damping[held] < 0.004].size > held.sum() / 2
    # the table names each mode's own order
    frame = r.to_frame()
    assert frame["order"].tolist() == r.mode_order.tolist()
    assert [m["order"] for m in r.to_dict()["records"][0]["modes"]] == r.mode_order.tolist()


def test_a_split_pole_gets_an_estimator_limited_interval(split_record):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        r = bench.identify(split_record, dt=DT, orders=range(2, 42, 2), order=20,
                           uncertainty=20)
    u = r.uncertainty
    strong = int(np.argmin(np.abs(r.frequency_hz - 6.62)))
    ratio = u["damping_std"][strong] / u["damping_crb"][strong]
    assert ratio > 3 and u["damping_estimator_limited"][strong]
    assert u["damping_estimator_limited"].dtype == bool
    msg = [str(w.message) for w in got if "far above the Cramér-Rao bound" in str(w.message)]
    assert len(msg) == 1 and f"damping of mode {strong + 1}: {ratio:.3g} times" in msg[0]
    assert "not claimed" in msg[0]
    row = r.to_frame().iloc[strong]
    assert bool(row["damping_estimator_limited"])
    doc = r.to_dict()["records"][0]["modes"][strong]["uncertainty"]
    assert doc["damping"]["estimator_limited"] is True
    assert "* estimator-limited" in r.to_text()


def test_an_efficient_estimate_is_not_flagged():
    y = _damped(2.0, 0.02)[:2000] + 0.01 * np.random.default_rng(3).standard_normal(2000)
    r = bench.identify(y, dt=DT, orders=range(2, 22, 2), uncertainty=40)
    u = r.uncertainty
    assert (u["damping_std"] < 3 * u["damping_crb"]).all()
    assert not u["damping_estimator_limited"].any()
    assert not u["frequency_estimator_limited"].any()
    assert "estimator-limited" not in r.to_text()


def test_median_rules_agree_between_the_report_and_the_bootstrap():
    d = np.array([0.5, 0.1, 0.3, 0.2])
    assert median_index(d) == 3  # the lower middle of 0.1, 0.2, 0.3, 0.5
    assert median_index(np.array([0.2, 0.2, 0.1])) == 0  # ties: the first (lowest order)
    w = 10.0
    s = -d * w + 1j * w * np.sqrt(1 - d**2)
    rows = np.stack([s, np.where([True, False, True, True], s, np.nan)])
    got = median_pole_rows(rows)
    assert got[0] == s[3] and got[1] == s[2]  # the lower middle of 4; the middle of 0.5, 0.3, 0.2
    assert np.isnan(median_pole_rows(np.full((1, 3), np.nan + 0j))).all()
    # batched equals one row at a time
    for k in range(2):
        assert median_pole_rows(rows[k:k + 1])[0] == got[k]


def test_every_physical_mode_has_its_own_order_where_no_order_holds_them_all():
    from bench.identification.reporting import mode_picks
    from bench.identification.stabilisation import Stabilisation, modes_of

    # mode 1 stable at orders 2..6 only, mode 2 at 8..12 only: no order holds both
    order = np.array([2, 4, 6, 8, 10, 12])
    f = np.array([1.0, 1.001, 1.0, 5.0, 5.001, 5.0])
    d = np.array([0.02, 0.021, 0.019, 0.01, 0.011, 0.012])
    s = 2 * np.pi * f * (-d + 1j * np.sqrt(1 - d**2))
    stab = Stabilisation(orders=tuple(range(2, 14, 2)), order=order, frequency_hz=f,
                         damping=d, pole=s, stability=np.array(["stable"] * 6),
                         mode=np.array([1, 1, 1, 2, 2, 2]), min_stable=3)
    local = np.zeros(6, int)
    _, one = modes_of(stab, local, None)  # one order for all: a mode without a pole there
    assert (one["index"] < 0).sum() == 1
    picks = mode_picks(stab, local)
    assert picks["order"].tolist() == [2, 10]  # the median dampings 0.02 and 0.011
    np.testing.assert_array_equal(picks["pole"], s[[0, 4]])
    assert picks["orders"] == [(2, 4, 6), (8, 10, 12)]


def test_a_bootstrap_record_takes_each_mode_as_its_median_pole_over_the_modes_orders():
    from bench.identification.bootstrap import _paired

    def pole(f, d):
        w = 2 * np.pi * f
        return complex(-d * w, w * np.sqrt(1 - d * d))

    dt = 0.01
    modes = np.array([pole(1.0, 0.02), pole(3.0, 0.01)])
    # two records; at order 4 only mode 1 is in its cluster, at 6 and 8 both
    at = {4: [[pole(1.0, 0.05)], [pole(1.0, 0.021)]],
          6: [[pole(1.0, 0.02), pole(3.0, 0.012)], [pole(1.0, 0.019), pole(3.0, 0.011)]],
          8: [[pole(1.0, 0.03), pole(3.0, 0.01)], [pole(1.6, 0.02), pole(3.0, 0.013)]]}
    z_at = {n: np.exp(np.concatenate([np.array(v), np.array(v).conj()], axis=1) * dt)
            for n, v in at.items()}
    out = _paired(z_at, modes, [(4, 6, 8), (6, 8)], dt)
    # record 0: mode 1 over 0.05, 0.02, 0.03 -> 0.03; mode 2 over 0.012, 0.01 -> 0.01 (lower)
    # record 1: 1.6 Hz lies outside mode 1's gate (0.5 Hz: half its frequency): 0.021, 0.019 ->
    # 0.019; mode 2: 0.011, 0.013 -> 0.011
    d = -out.real / np.abs(out)
    np.testing.assert_allclose(d, [[0.03, 0.01], [0.019, 0.011]], rtol=1e-9)
    # batched equals one record at a time
    for k in range(2):
        one = _paired({n: z[k:k + 1] for n, z in z_at.items()}, modes, [(4, 6, 8), (6, 8)], dt)
        np.testing.assert_array_equal(one[0], out[k])
