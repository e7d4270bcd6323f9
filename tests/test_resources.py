"""Bounded resources and clean failure: every check before any directory is created, memory
estimated and refused, workers capped and never outliving their parent, reads bounded."""

import os
import signal
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest
from tomli_w import dumps

from bench import sweep
from bench.config import ConfigError, load_config, parse_config
from bench.sweep import available_cpus, check_memory, run_unit, unit_bytes
from bench.units import WorkUnit

from .helpers import invoke, study_doc, write

SMALL = study_doc(columns=[80], snr_db=[10.0], realisations=3)




# ------------------------------------------------------------------ before any directory


def test_jobs_beyond_the_cpus_are_capped(tmp_path):
    cpus = available_cpus()
    doc = study_doc(columns=[60, 80, 100, 120], snr_db=[10.0], realisations=4)
    doc["run"]["jobs"] = 1_000_000
    cfg = write(tmp_path, doc)
    for extra in ([], ["--jobs", "64"]):
        out = tmp_path / f"run{len(extra)}"
        res = invoke("run", cfg, "--out", out, "--quiet", *extra)
        assert res.exit_code == 0, res.output
        asked = 64 if extra else 1_000_000
        assert f"{asked} worker processes asked for (run.jobs or --jobs), more than the " \
            f"{cpus} CPUs available" in res.output
        import json

        assert json.loads((out / "manifest.json").read_text())["jobs"] <= cpus


@pytest.mark.parametrize(("address", "needle"), [
    ("garbage", "expected a Dask scheduler address"),
    ("tcp://", "expected a Dask scheduler address"),
    ("tcp://127.0.0.1:99999", "expected a Dask scheduler address"),
    ("tcp://127.0.0.1:1", "cannot connect to a Dask scheduler"),
])
def test_a_bad_dask_scheduler_is_refused_before_the_directory(tmp_path, monkeypatch, address,
                                                             needle):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sweep.DaskBackend.__init__, "__defaults__", (1.0,))  # 1 s, not 10 s
    cfg = write(tmp_path, SMALL)
    res = invoke("run", cfg, "--out", tmp_path / "never", "--backend", "dask", "--scheduler",
                 address)
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output
    assert not (tmp_path / "never").exists()


def test_a_huge_column_range_is_refused_without_listing_it():
    doc = study_doc(columns={"start": 60, "stop": 10**10})
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"sweep\.columns\.stop = 10000000000: leaves H1"):
            parse_config(doc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20, peak


def test_validating_a_long_record_holds_no_copy_of_it():
    n = 4 * 10**6
    doc = study_doc(columns=[n // 2], snr_db=[10.0], realisations=1)
    doc["signal"]["samples"] = n
    tracemalloc.start()
    try:
        cfg = parse_config(doc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert cfg.signal.samples == n
    assert peak < 0.1 * 8 * n, peak  # the record alone would be 8 n bytes


def test_a_record_no_machine_holds_is_refused_by_arithmetic():
    doc = study_doc(columns=[10], snr_db=[10.0, 5.0, 20.0], realisations=1)
    doc["signal"]["samples"] = 10**9
    with pytest.raises(ConfigError, match=r"signal\.samples = 1000000000: one realisation's "
                                          r"records .* GiB of memory"):
        parse_config(doc)


def test_a_unit_that_would_not_fit_is_refused_with_the_estimate(tmp_path):
    doc = study_doc(columns=[5 * 10**6], snr_db=[10.0], realisations=100)
    doc["signal"]["samples"] = 10**7
    cfg = write(tmp_path, doc)
    res = invoke("run", cfg, "--out", tmp_path / "never")
    assert res.exit_code == 2, res.output
    assert "run.chunk = 4: 1 worker(s) would each need about" in res.output and "TiB" in res.output
    assert "more than the" in res.output and "of memory available" in res.output
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(("methods", "algorithm", "mimo"), [
    (["era", "mstd"], "fast", False),
    (["era", "mstd"], "svd", False),
    (["kung", "tls-esprit", "ls"], "fast", False),
    (["mstd-iter"], "fast", False),
    (["era", "mstd"], "fast", True),
])
def test_the_memory_estimate_bounds_what_a_unit_allocates(methods, algorithm, mimo):
    # oracle: the peak that tracemalloc sees numpy allocate while the unit runs (numpy reports
    # its data buffers to tracemalloc); the estimate must bound it, and not by far
    doc = study_doc(columns=[90], snr_db=[10.0, 5.0], realisations=40)
    doc["estimate"].update(methods=methods, algorithm=algorithm, reference=methods[0])
    doc["run"]["chunk"] = 40
    if mimo:
        doc["signal"].update(outputs=2, inputs=2)
        for m in doc["signal"]["modes"]:
            m.update(shape=[1.0, 0.5], participation=[1.0, -0.5])
    cfg = parse_config(doc)
    tracemalloc.start()
    try:
        run_unit(cfg, WorkUnit(90, 0, 40))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = unit_bytes(cfg)
    assert peak <= estimate <= 4 * peak, (peak, estimate)


def test_the_memory_rule_counts_every_worker():
    cfg = parse_config(SMALL)
    need = unit_bytes(cfg) + sweep.PROCESS_BYTES
    check_memory(cfg, 2, available=2 * need + 10**6)
    with pytest.raises(ConfigError, match="2 worker"):
        check_memory(cfg, 2, available=2 * need - 10**6)


# ------------------------------------------------------------------ workers and signals


SLOW = study_doc(columns=list(range(60, 141, 4)), snr_db=[10.0, 5.0], realisations=600)
SLOW["run"] = {"jobs": 2, "chunk": 3}


def _session_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_do_not_outlive_their_parent(tmp_path, sig):
    cfg = write(tmp_path, SLOW)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(cfg), "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "chunks").exists() and len(list((out / "chunks").glob("*.npz"))) >= 10:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be stopped"
    os.kill(proc.pid, sig)  # the parent alone, as a CI timeout or the OOM killer does
    _, err = proc.communicate(timeout=60)
    deadline = time.monotonic() + 5
    while _session_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    leftover = subprocess.run(["ps", "-o", "pid,cmd", "-g", str(proc.pid)], capture_output=True,
                              text=True).stdout
    assert not _session_alive(proc.pid), leftover
    import json

    status = json.loads((out / "manifest.json").read_text())["status"]
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert status == "interrupted" and "re-run the same command to resume" in err
        assert "Traceback" not in err
    else:
        assert status == "running"  # nothing can record a SIGKILL; the reader tells it apart
        res = invoke("verify", out)
        assert res.exit_code == 2 and "was killed" in res.output


@pytest.fixture(scope="module")
def start_up():
    """Seconds until this interpreter runs the package's first line (before that, a Ctrl-C
    meets the interpreter's own start-up, which no program can handle)."""
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", "import bench.errors"], check=True)
    return time.monotonic() - t0


@pytest.mark.parametrize("after", [0.0, 0.1, 0.3, 0.6, 1.0])
def test_ctrl_c_at_any_instant_is_clean(tmp_path, start_up, after):
    # from importing the command's modules to starting workers and running units
    cfg = write(tmp_path, SLOW)
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(cfg), "--out",
                             str(tmp_path / "run"), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(2.0 * start_up + after)  # under load a child starts slower than the probe
    # as a terminal's Ctrl-C, to the whole process group; again if the first fell in the few
    # milliseconds while workers are forked (the one window in which it is not seen)
    for _ in range(3):
        os.killpg(proc.pid, signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=3)
            break
        except subprocess.TimeoutExpired:
            continue
    else:
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.startswith("mstd-bench: interrupted"), err
    assert err.count("\n") == 1, err


# ------------------------------------------------------------------ bounded reads


def test_a_config_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + dumps(SMALL).encode())
    assert load_config(path).name == "t"
    res = invoke("run", path, "--out", tmp_path / "run", "--quiet")
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("kind", ["device", "fifo", "directory", "oversized"])
def test_reading_a_config_is_bounded(tmp_path, kind):
    if kind == "device":
        path = "/dev/zero"
    elif kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)  # opening it for reading would wait for a writer forever
    elif kind == "directory":
        path = tmp_path
    else:
        path = tmp_path / "big.toml"
        path.write_text("# " + "x" * 2**21 + "\n" + dumps(SMALL))
    res = invoke("run", path, "--out", tmp_path / "never")
    assert res.exit_code == 2, res.output
    assert res.output.startswith(f"mstd-bench: error: {path}: ")
    assert not (tmp_path / "never").exists()


def test_reading_a_data_file_is_bounded(tmp_path):
    for path in ("/dev/zero", tmp_path):
        res = invoke("identify", path, "--dt", "0.1")
        assert res.exit_code == 2 and "not a regular file" in res.output or \
            "is a directory" in res.output, res.output


def test_identify_reads_a_record_with_a_byte_order_mark(tmp_path):
    t = np.arange(200) * 0.2
    y = np.exp(-0.02 * t) * np.sin(t)
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbfy\n" + "\n".join(repr(float(v)) for v in y).encode())
    res = invoke("identify", path, "--dt", "0.2", "--order", "2", "--format", "csv")
    assert res.exit_code == 0, res.output
    assert res.output.splitlines()[1].startswith("y,1,0.159")


# ------------------------------------------------------------------ found by a hostile trial


def test_an_option_the_parser_refuses_is_one_line_with_the_value():
    for args, needle in ((["run", "smoke", "--jobs", "0"], "'--jobs'"),
                         (["compare", "a", "b", "--alpha", "x"], "'--alpha'"),
                         (["run", "smoke", "--nosuch"], "No such option: --nosuch")):
        res = subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True,
                             text=True)
        assert res.returncode == 2, res.stderr
        assert res.stderr.startswith("mstd-bench: error: ") and res.stderr.count("\n") == 1
        assert needle in res.stderr, res.stderr
    assert "(given: '0')" in subprocess.run(
        [sys.executable, "-m", "bench", "run", "smoke", "--jobs", "0"], capture_output=True,
        text=True).stderr


@pytest.mark.parametrize(("change", "field", "needle"), [
    (lambda d: (d["sweep"].update(realisations=60_000_000, columns=[80]),
                d["run"].update(chunk=1)), "run.chunk", "60,000,000 work units"),
    (lambda d: (d["signal"].update(outputs=1500, inputs=1500), [m.update(
        shape=[1.0] * 1500, participation=[1.0] * 1500) for m in d["signal"]["modes"]],
        d["estimate"].update(methods=["era", "mstd"])), "signal.samples",
     "one realisation's records"),
    (lambda d: d.update(name="a" * 300), "name", "1 to 100 letters"),
])
def test_what_no_machine_holds_is_refused_at_once(change, field, needle):
    doc = study_doc(columns=[80], snr_db=[10.0], realisations=3)
    change(doc)
    t0 = time.monotonic()
    with pytest.raises(ConfigError) as info:
        parse_config(doc)
    assert info.value.field == field and needle in str(info.value), str(info.value)
    assert time.monotonic() - t0 < 5.0  # by arithmetic, not after evaluating anything large


def test_ctrl_c_once_the_work_is_done_neither_hangs_nor_lies(tmp_path):
    doc = study_doc(columns=[60, 80, 100, 120], snr_db=[10.0, 5.0], realisations=60)
    doc["run"] = {"jobs": 2, "chunk": 10}
    cfg = write(tmp_path, doc)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(cfg), "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "chunks").exists() and len(list((out / "chunks").glob("*.npz"))) == 24:
            break
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)  # while tables and figures are written, or after
    _, err = proc.communicate(timeout=30)  # a hang fails here
    assert proc.returncode in (0, 130), err
    assert "Traceback" not in err and err.count("\n") <= 1, err
    import json

    status = json.loads((out / "manifest.json").read_text())["status"]
    assert status == ("complete" if proc.returncode == 0 else status)
    if status == "complete":
        assert (out / "fig1.png").exists()


def test_sigterm_during_the_imports_is_one_line(start_up):
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", "smoke", "--out",
                             "/nonexistent/never"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(2.0 * start_up)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode in (143, 2), err  # 2: it got to refuse the --out first
    assert "Traceback" not in err and err.count("\n") == 1, err


def test_perf_refuses_an_out_it_cannot_create_before_timing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = invoke("perf", "--quick", "--out", blocker / "sub")
    assert res.exit_code == 2 and "is not a directory" in res.output
    assert "round" not in res.output


@pytest.mark.parametrize("command", [("init", "{long}.toml"), ("run", "{long}.toml"),
                                     ("verify", "{long}"), ("init", "/proc/x.toml")],
                         ids=["init-long-name", "run-long-name", "verify-long-name",
                              "init-uncreatable"])
def test_a_path_the_system_refuses_is_one_message(tmp_path, command):
    """A name too long for the file system, or a directory where nothing can be created, is
    the user's input: one line naming the path, exit 2, no traceback."""
    args = [a.format(long="a" * 300) for a in command]
    res = invoke(*args)
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1
    assert args[-1][:40] in res.output and ".tmp" not in res.output


def test_a_run_directory_named_after_its_shipped_config_does_not_hide_it(tmp_path, monkeypatch):
    """``run smoke --out smoke`` twice from the same directory: the second run resumes (the
    directory ``smoke`` is not the config ``smoke``)."""
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        res = invoke("run", "smoke", "--out", "smoke", "--quiet", "--realisations", "2")
        assert res.exit_code == 0, res.output
    assert (tmp_path / "smoke" / "summary.csv").is_file()
