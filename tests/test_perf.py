"""The benchmark's sampling arithmetic (no timing is asserted: the clock is simulated)."""

import bench.perf as perf


def test_a_sample_repeats_the_study_until_its_minimum_duration(monkeypatch):
    clock = {"now": 100.0}
    calls = []

    def fake_sweep(cfg, jobs):
        calls.append(jobs)
        clock["now"] += 3.0  # each run of the study takes 3 s on the simulated clock
        return len(calls)

    monkeypatch.setattr(perf, "run_sweep", fake_sweep)
    res, seconds, runs = perf._sampled(None, 2, 10.0, clock=lambda: clock["now"])
    assert (runs, seconds, res) == (4, 3.0, 4)  # 3, 6, 9 s are short of 10; 12 s is not
    assert calls == [2, 2, 2, 2]
    calls.clear()
    assert perf._sampled(None, 1, 0.0, clock=lambda: clock["now"])[1:] == (3.0, 1)  # --quick
