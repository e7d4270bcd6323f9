"""The run directory is the user's: no file of theirs touched, one writer at a time, atomic files
with the user's permissions, an honest status, and damage refused (or repaired) with a message."""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench import pipeline, plotting
from bench.config import parse_config
from bench.store import RunLock, lock_holder, study_differences

from .events import GUARD, Watch, cli, count, frozen, hooks, start, start_held
from .helpers import ROOT, invoke, study_doc, write

SMALL = study_doc(columns=[80, 100, 120], snr_db=[10.0], realisations=4)
TABLES = ["summary.csv", "differences.csv", "trends.csv", "claims.csv"]




def snapshot(root, lock=True):
    """Every file below ``root`` with its bytes (but the lock's, unless ``lock``: a command
    that takes the lock writes who holds it)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and (lock or p.name != ".mstd-bench.lock")}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    d = tmp_path_factory.mktemp("finished")
    cfg = write(d, SMALL)
    res = invoke("run", cfg, "--out", d / "run", "--quiet")
    assert res.exit_code == 0, res.output
    return cfg, d / "run"


@pytest.fixture
def copy(finished, tmp_path):
    """A private copy of the finished run (and its config)."""
    cfg, run = finished
    shutil.copytree(run, tmp_path / "run")
    return cfg, tmp_path / "run"


# ------------------------------------------------------------------ the user's files


def test_a_non_empty_directory_without_a_manifest_is_refused_and_untouched(tmp_path):
    out = tmp_path / "mine"
    (out / "chunks").mkdir(parents=True)
    (out / "summary.csv").write_text("my own table\n")
    (out / "fig1.png").write_bytes(b"my own figure")
    (out / "chunks" / "p0000_c00080_k00000000-00000004.npz").write_bytes(b"my own archive")
    (out / "chunks" / ".p0000_c00080_k00000000-00000004.npz.x.tmp").write_bytes(b"mine too")
    before = snapshot(out)
    cfg = write(tmp_path, SMALL)
    for extra in ([], ["--force"]):
        res = invoke("run", cfg, "--out", out, *extra)
        assert res.exit_code == 2, res.output
        assert "is not empty" in res.output and "no manifest.json" in res.output
        assert snapshot(out) == before
        assert sorted(p.name for p in out.iterdir()) == ["chunks", "fig1.png", "summary.csv"]


def test_force_removes_only_what_the_tool_wrote(copy, tmp_path, no_figures):
    _, out = copy
    (out / "notes.txt").write_text("keep me")
    (out / "chunks" / "mine.txt").write_text("keep me too")
    (out / "my-plot.png").write_bytes(b"mine")
    other = write(tmp_path, {**SMALL, "sweep": {**SMALL["sweep"], "seed": 99}}, "other.toml")
    res = invoke("run", other, "--out", out, "--quiet")
    assert res.exit_code == 2 and "another study" in res.output
    res = invoke("run", other, "--out", out, "--quiet", "--force")
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "keep me"
    assert (out / "chunks" / "mine.txt").read_text() == "keep me too"
    assert (out / "my-plot.png").read_bytes() == b"mine"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 99
    assert json.loads((out / "provenance.json").read_text())["resumed_units"] == 0
    # every work file now is the new study's
    for f in (out / "chunks").glob("*.npz"):
        with np.load(f) as z:
            assert str(z["study_hash"]) == manifest["study_hash"]


def test_an_empty_out_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = write(tmp_path, SMALL)
    res = invoke("run", cfg, "--out", "")
    assert res.exit_code == 2 and "--out = ''" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


SWEPT = {**study_doc(columns=[40, 50], snr_db=[10.0], realisations=2),
         "name": "swept"}
SWEPT["signal"] = {**SWEPT["signal"], "samples": 100}
SWEPT["sweep"]["axes"] = {"samples": [100, 120]}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A finished swept run without figures and, as an earlier version left one, without
    claims.csv (its manifest does not list one)."""
    out = tmp_path_factory.mktemp("swept") / "run"
    pipeline.run_study(parse_config(SWEPT), out, figures=False)
    _edit_manifest(out, lambda m: m["outputs"].pop("claims.csv"))
    (out / "claims.csv").unlink()
    return out


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run interrupted before it wrote any table: its manifest lists no table or figure."""
    d = tmp_path_factory.mktemp("interrupted")
    cfg = write(d, SMALL)

    def stop(*a, **k):
        raise KeyboardInterrupt

    import bench.stats

    real, bench.stats.trends_table = bench.stats.trends_table, stop
    try:
        with pytest.raises(KeyboardInterrupt):
            pipeline.run_study(parse_config(SMALL), d / "run")
    finally:
        bench.stats.trends_table = real
    assert json.loads((d / "run" / "manifest.json").read_text())["status"] == "interrupted"
    return cfg, d / "run"


def _private(tmp_path, run):
    shutil.copytree(run, tmp_path / "run")
    return tmp_path / "run"


# name -> (the run directory, the file the user put there, the command that would write it)
USERS_FILES = {
    "claims.csv of a swept run, by verify": ("swept", "claims.csv", lambda cfg, out: [
        "verify", out]),
    "a figure against a swept field, by plot": ("swept", "differences-vs-samples.png",
                                                lambda cfg, out: ["plot", out, "--x", "samples"]),
    "a figure, by resuming an interrupted run": ("interrupted", "fig1.png", lambda cfg, out: [
        "run", cfg, "--out", out]),
    "a table, by resuming an interrupted run": ("interrupted", "summary.csv", lambda cfg, out: [
        "run", cfg, "--out", out]),
    "a table, by run --force of another study": ("interrupted", "trends.csv", lambda cfg, out: [
        "run", cfg, "--out", out, "--force", "--seed", "99"]),
    "the provenance record, by resuming": ("interrupted-old", "provenance.json",
                                           lambda cfg, out: ["run", cfg, "--out", out]),
}


@pytest.mark.parametrize("case", USERS_FILES)
def test_a_file_the_manifest_does_not_list_is_never_replaced(swept, interrupted, tmp_path, case):
    """A file of one of the tool's names that the manifest does not list is the user's: the
    command that would write it is refused naming it, and nothing in the directory changes."""
    kind, name, command = USERS_FILES[case]
    cfg, _ = interrupted
    out = _private(tmp_path, swept if kind == "swept" else interrupted[1])
    if kind == "interrupted-old":  # a manifest of an earlier version, before the record existed
        _edit_manifest(out, lambda m: m["outputs"].pop("provenance.json"))
        (out / "provenance.json").unlink()
    (out / name).write_text("mine\n")
    before = snapshot(out, lock=False)
    res = invoke(*command(cfg, out))
    assert res.exit_code == 2, res.output
    assert res.output.startswith(f"mstd-bench: error: {out / name} is not a file this tool "
                                 "wrote (manifest.json does not list it)"), res.output
    assert res.output.count("\n") == 1 and "nothing was changed" in res.output
    assert snapshot(out, lock=False) == before


def test_what_the_tool_records_before_writing_it_is_its_own(tmp_path, monkeypatch, swept):
    """Every name is in the manifest before its file is written: a run stopped just after
    writing a table, or after a plot, resumes over its own files."""
    from bench.store import RunStore

    real = RunStore.write_table

    def write_then_stop(self, name, table):
        real(self, name, table)
        raise KeyboardInterrupt

    monkeypatch.setattr(RunStore, "write_table", write_then_stop)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        pipeline.run_study(parse_config(SMALL), out)
    assert (out / "summary.csv").is_file()
    monkeypatch.undo()
    cfg = write(tmp_path, SMALL)
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    listed = json.loads((out / "manifest.json").read_text())["outputs"]
    assert {*TABLES, "timing.csv", "provenance.json", "fig1.png", "efficiency.pdf"} <= set(listed)
    # verify on a swept run writes a claims.csv of its own once none of the user's is there
    out = _private(tmp_path / "s", swept)
    assert invoke("verify", out).exit_code == 0
    assert invoke("verify", out).exit_code == 0  # and replaces it: it is listed
    assert "claims.csv" in json.loads((out / "manifest.json").read_text())["outputs"]


FIGURED = study_doc(columns=[60, 80, 100, 120], snr_db=[10.0], realisations=8)
FIGURED["run"] = {"jobs": 2, "chunk": 4}
#: Files a user may name as the tool's temporaries look: never removed.
LOOK_ALIKES = [".fig1.png.mine.tmp", ".fig1.png.abcdefgh.tmp", ".notes.txt.abcdefgh.mstd-bench-tmp",
               ".fig1.png.abc.mstd-bench-tmp"]


def _temporaries(out):
    return sorted(p.name for p in out.glob(".*.mstd-bench-tmp") if p.name not in LOOK_ALIKES)


def test_a_figure_half_written_by_a_killed_run_is_removed_by_the_resume(tmp_path):
    cfg = write(tmp_path, FIGURED)
    out = tmp_path / "run"
    proc = start_held(cli("run", cfg, "--out", out, "--quiet"), tmp_path / "hooks",
                      "matplotlib.figure:Figure.savefig")
    os.killpg(proc.pid, signal.SIGKILL)  # while a worker writes a figure
    proc.communicate(timeout=GUARD)
    left = _temporaries(out)
    assert left and all(n.startswith((".fig1.", ".efficiency.")) for n in left), left
    for name in LOOK_ALIKES:
        (out / name).write_text("mine")
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 0, res.output
    assert _temporaries(out) == []
    assert all((out / name).read_text() == "mine" for name in LOOK_ALIKES)


def test_a_full_disk_while_the_figures_are_written_leaves_no_temporary(tmp_path):
    cfg = write(tmp_path, FIGURED)
    out = tmp_path / "run"
    env = hooks(tmp_path / "hooks", ("before", "matplotlib.figure:Figure.savefig", "ENOSPC",
                                     "workers"))
    res = subprocess.run(cli("run", cfg, "--out", out, "--quiet"), env=env, capture_output=True,
                         text=True, timeout=GUARD)
    assert res.returncode == 2, res.stderr
    assert res.stderr == f"mstd-bench: error: cannot write to {out}: No space left on device\n"
    assert json.loads((out / "manifest.json").read_text())["status"] == "failed"
    assert list(out.glob(".*tmp")) == []


def test_a_writer_failing_while_it_handles_a_full_disk_reports_the_full_disk(tmp_path):
    # matplotlib's PDF backend, refused by a full disk, raises AttributeError while handling
    # the refusal: the command must say "No space left on device", not show a traceback
    import errno

    from bench.files import atomic_write

    def write(path):
        path.write_bytes(b"%PDF")
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError:
            raise AttributeError("'Stream' object has no attribute 'pos'") from None

    with pytest.raises(OSError) as info:
        atomic_write(tmp_path / "fig1.pdf", write)
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


def test_a_killed_plot_leaves_a_temporary_the_next_command_removes(copy, tmp_path):
    _, out = copy
    # the pages are drawn in worker processes: the first to save kills the command's whole group
    env = hooks(tmp_path / "hooks", ("before", "matplotlib.figure:Figure.savefig", "SIGKILL>group",
                                     "workers"))
    proc = start(cli("plot", out), env=env)
    proc.communicate(timeout=GUARD)
    assert proc.returncode == -signal.SIGKILL
    assert _temporaries(out)  # of whichever page a worker saved first
    (out / LOOK_ALIKES[0]).write_text("mine")
    assert invoke("verify", out).exit_code == 0
    assert _temporaries(out) == [] and (out / LOOK_ALIKES[0]).read_text() == "mine"


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_plot_removes_what_it_left_half_written(copy, tmp_path, sig):
    # a worker about to save a page interrupts the command's group and then holds the page's
    # temporary file open for good: the command must stop it and remove the file itself
    _, out = copy
    # hooks on one call nest, the last listed outermost: the signal is sent, then the block
    env = hooks(tmp_path / "hooks",
                ("before", "matplotlib.figure:Figure.savefig", "block", "workers"),
                ("before", "matplotlib.figure:Figure.savefig", f"{sig}>group", "workers"))
    proc = start(cli("plot", out), env=env)
    _, err = proc.communicate(timeout=GUARD)
    assert proc.returncode == 128 + getattr(signal, sig), err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert _temporaries(out) == []


# ------------------------------------------------------------------ another study


def _doc_with(change):
    doc = json.loads(json.dumps(SMALL))
    change(doc)
    return doc


def _mode_damping(doc):
    doc["signal"]["modes"][1]["damping"] = 0.03


# name -> (a change of the study, what the refusal names)
CHANGES = {
    "realisations": (lambda d: d["sweep"].update(realisations=5),
                     "(sweep.realisations: 4 in the run, 5 now)"),
    "seed and SNRs": (lambda d: d["sweep"].update(seed=3, snr_db=[10.0, 5.0]),
                      "(sweep.snr_db: [10.0] in the run, [10.0, 5.0] now; sweep.seed: 7 in the "
                      "run, 3 now)"),
    "a mode's damping": (_mode_damping, "(signal.modes.2.damping: 0.02 in the run, 0.03 now)"),
    "the estimators": (lambda d: d["estimate"].update(methods=["era", "mstd", "kung"]),
                       '(estimate.methods: ["era", "mstd"] in the run, ["era", "mstd", "kung"] '
                       "now)"),
    "column fractions": (lambda d: d["sweep"].update(columns={"fractions": [0.4, 0.5]}),
                         '(sweep.columns: [80, 100, 120] in the run, {"fractions": [0.4, 0.5]} '
                         "now)"),
    "the noise": (lambda d: d.update(noise={"kind": "ar1", "phi": 0.5}),
                  '(noise: absent in the run, {"kind": "ar1", "phi": 0.5} now)'),
}


@pytest.mark.parametrize("change", CHANGES)
def test_another_study_is_refused_naming_what_differs(copy, tmp_path, change):
    _, out = copy
    edit, needle = CHANGES[change]
    cfg = write(tmp_path, _doc_with(edit), "changed.toml")
    before = snapshot(out, lock=False)
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 2, res.output
    assert res.output == (f"mstd-bench: error: {out} holds results of another study {needle}; "
                          "choose another --out or pass --force to replace them\n")
    assert snapshot(out, lock=False) == before


def test_a_changed_digest_is_named_by_its_start_inside_its_quotes():
    old = {"format_version": 1, "config": {}, "estimators": [{"name": "mine", "sha256": "a" * 64}]}
    new = {"format_version": 1, "config": {}, "estimators": [{"name": "mine", "sha256": "b" * 64}]}
    assert study_differences(old, new) == [
        f'estimators.mine.sha256: "{"a" * 48}..." in the run, "{"b" * 48}..." now']


def test_the_run_settings_are_not_the_study(copy, no_figures):
    cfg, out = copy
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "2")  # [run] never changes a result
    assert res.exit_code == 0, res.output


def test_a_suite_holds_its_directorys_lock(tmp_path):
    out = tmp_path / "su"
    out.mkdir()
    lock = RunLock(out, "mstd-bench suite (another)")
    try:
        res = invoke("suite", "--methods", "era", "--realisations", "2", "--out", out, "--quiet")
    finally:
        lock.release()
    assert res.exit_code == 2, res.output
    assert res.output.startswith(f"mstd-bench: error: {out} is in use by pid {os.getpid()}")
    assert res.output.count("\n") == 1 and sorted(p.name for p in out.iterdir()) == [
        ".mstd-bench.lock"]  # no scenario was run


def test_a_suite_over_runs_of_other_estimators_needs_force(tmp_path):
    out = tmp_path / "su"
    res = invoke("suite", "--methods", "kung,ls", "--realisations", "2", "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    before = snapshot(out, lock=False)
    res = invoke("suite", "--methods", "kung,ls,era", "--realisations", "2", "--out", out)
    assert res.exit_code == 2, res.output
    assert res.output.startswith(f"mstd-bench: error: {out / 'note'} holds results of another "
                                 'study (estimate.methods: ["kung", "ls"] in the run, ["kung", '
                                 '"ls", "era"] now')
    assert "pass --force to replace them" in res.output and res.output.count("\n") == 1
    assert snapshot(out, lock=False) == before  # no scenario was run or replaced


# ------------------------------------------------------------------ the committed results


def test_the_same_results_give_the_same_files_and_the_machine_stays_out(copy, tmp_path):
    """Recomputed from nothing (as `reproduce` in a fresh clone, which has no work files), a run
    rewrites every file it commits byte for byte: times, versions, the command and the machine
    are in provenance.json, which (with timing.csv) the repository does not track."""
    cfg, out = copy
    before = snapshot(out)
    shutil.rmtree(out / "chunks")
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "2")
    assert res.exit_code == 0, res.output
    after = snapshot(out)
    noisy = {"provenance.json", "timing.csv", ".mstd-bench.lock"}
    committed = [n for n in before if n not in noisy and not n.startswith("chunks/")]
    assert {"manifest.json", "summary.csv", "fig1.png", "fig1.pdf"} <= set(committed)
    assert {n: after[n] for n in committed} == {n: before[n] for n in committed}
    manifest = json.loads(after["manifest.json"])
    assert not {"versions", "git", "command", "started_utc", "finished_utc", "jobs",
                "resumed_units"} & set(manifest)
    assert before["provenance.json"] != after["provenance.json"]
    if (ROOT / ".git").exists():
        ignored = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index",
                                  "results/fig1/provenance.json", "results/fig1/timing.csv",
                                  "results/suite/note/timing.csv"],
                                 capture_output=True, text=True)
        assert ignored.stdout.split() == ["results/fig1/provenance.json",
                                          "results/fig1/timing.csv",
                                          "results/suite/note/timing.csv"]


# ------------------------------------------------------------------ one writer at a time


def test_a_locked_directory_is_refused_naming_the_holder(copy):
    cfg, out = copy
    lock = RunLock(out, "mstd-bench run elsewhere.toml")
    before = snapshot(out)
    try:
        assert f"pid {os.getpid()}" in lock_holder(out)
        for args in (["run", cfg, "--out", out], ["plot", out], ["verify", out]):
            res = invoke(*args)
            assert res.exit_code == 2, res.output
            assert f"in use by pid {os.getpid()}" in res.output
            assert "mstd-bench run elsewhere.toml" in res.output
        assert snapshot(out) == before
    finally:
        lock.release()
    assert lock_holder(out) is None
    assert invoke("verify", out).exit_code == 0


def test_a_second_run_while_the_first_writes_is_refused_and_nothing_mixes(tmp_path):
    doc = study_doc(columns=list(range(60, 141, 8)), snr_db=[10.0, 5.0], realisations=60)
    doc["run"] = {"jobs": 1, "chunk": 5}
    a = write(tmp_path, doc, "a.toml")
    b = write(tmp_path, {**doc, "sweep": {**doc["sweep"], "seed": 8}}, "b.toml")
    out = tmp_path / "shared"
    first = start(cli("run", a, "--out", out, "--quiet"))
    with Watch(tmp_path, out, out / "chunks") as watch:
        watch.until(lambda: count(out / "chunks", "*.npz") >= 1, first)  # it holds the lock
    with frozen(first):  # the first cannot finish meanwhile
        second = subprocess.run(cli("run", b, "--out", out, "--quiet"), capture_output=True,
                                text=True)
    _, err = first.communicate(timeout=GUARD)
    assert first.returncode == 0, err
    assert second.returncode == 2, second.stderr
    assert f"in use by pid {first.pid}" in second.stderr and "Traceback" not in second.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["seed"] == 7
    for f in (out / "chunks").glob("*.npz"):
        with np.load(f) as z:
            assert str(z["study_hash"]) == manifest["study_hash"]


# ------------------------------------------------------------------ atomic files, permissions


def test_every_file_gets_the_users_umask(tmp_path):
    cfg = write(tmp_path, SMALL)
    out = tmp_path / "run"
    subprocess.run(["sh", "-c", f"umask 027 && {sys.executable} -m bench run {cfg} --out {out} "
                    "--quiet --jobs 1"], check=True, capture_output=True)
    for name in TABLES + ["manifest.json", "fig1.png", "fig1.pdf", "efficiency.png"]:
        assert (out / name).stat().st_mode & 0o777 == 0o640, name
    for f in (out / "chunks").glob("*.npz"):
        assert f.stat().st_mode & 0o777 == 0o640


def test_a_figure_is_never_half_written(copy, monkeypatch):
    _, out = copy
    before = (out / "fig1.png").read_bytes()

    def killed(self, fname, **kw):  # as if the process died half-way through writing
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(plotting.Figure, "savefig", killed)
    with pytest.raises(KeyboardInterrupt):
        pipeline.render(out, jobs=1)  # in this process, where savefig is replaced
    assert (out / "fig1.png").read_bytes() == before
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_failed_run_says_so_and_resumes(tmp_path, monkeypatch):
    cfg = parse_config(SMALL)
    out = tmp_path / "run"

    def boom(*a, **k):
        raise RuntimeError("boom")

    import bench.stats

    monkeypatch.setattr(bench.stats, "trends_table", boom)
    with pytest.raises(RuntimeError):
        pipeline.run_study(cfg, out, command="test")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "boom" in manifest["error"]
    assert lock_holder(out) is None
    res = invoke("verify", out)
    assert res.exit_code == 2 and "status 'failed': RuntimeError: boom" in res.output
    monkeypatch.undo()
    outcome = pipeline.run_study(cfg, out, command="test", figures=False)  # figures: not the point here
    assert outcome.resumed == outcome.units
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"


# ------------------------------------------------------------------ damage


def _truncate(path):
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-2]))


def _text_cell(path):
    table = pd.read_csv(path).astype(object)
    table.loc[1, table.columns[7]] = "abc"
    table.to_csv(path, index=False)


def _self_link(path):
    path.unlink()
    path.symlink_to(path.name)


# name -> (file, how it is spoilt, what the refusal says, what `run` says: None where `run`
# repairs it, since it rewrites its own tables)
DAMAGE = {
    "manifest is a JSON list": ("manifest.json", lambda p: p.write_text("[]"), "not an object",
                                "not an object"),
    "manifest is not JSON": ("manifest.json", lambda p: p.write_text("{"), "not valid JSON",
                             "not valid JSON"),
    "manifest is a directory": ("manifest.json", lambda p: (p.unlink(), p.mkdir()),
                                "is a directory", "is a directory"),
    "summary is a directory": ("summary.csv", lambda p: (p.unlink(), p.mkdir()),
                               "is a directory", "is a directory"),
    "summary is unreadable": ("summary.csv", _self_link, "cannot be read",
                              "is not a regular file"),
    "summary is missing": ("summary.csv", lambda p: p.unlink(), "not found", None),
    "summary is truncated": ("summary.csv", _truncate, "truncated", None),
    "summary has only a header": ("summary.csv",
                                  lambda p: p.write_text(p.read_text().splitlines()[0] + "\n"),
                                  "rows where the manifest records", None),
    "summary is empty": ("summary.csv", lambda p: p.write_text(""), "empty", None),
    "summary has a text cell": ("summary.csv", _text_cell, "'abc' is not a number", None),
    "run was killed": ("manifest.json", lambda p: p.write_text(
        p.read_text().replace('"status": "complete"', '"status": "running"')), "was killed",
        None),
}


@pytest.mark.parametrize("command", ["plot", "verify", "compare", "run"])
@pytest.mark.parametrize("damage", DAMAGE)
def test_a_damaged_run_directory_is_one_message(copy, tmp_path, damage, command, no_figures):
    cfg, out = copy
    name, spoil, needle, run_needle = DAMAGE[damage]
    spoil(out / name)
    if command == "compare":
        res = invoke("compare", out, out)
    elif command == "run":
        res = invoke("run", cfg, "--out", out, "--quiet")
    else:
        res = invoke(command, out)
    if command == "run":
        if run_needle is None:
            assert res.exit_code == 0, res.output
            assert pd.read_csv(out / "summary.csv").mean_damping.notna().all()
            return
        needle = run_needle
    assert res.exit_code == 2, res.output
    assert res.output.startswith("mstd-bench: error: ") and res.output.count("\n") == 1
    assert needle in res.output, res.output


def test_damaged_work_files_are_recomputed(copy, no_figures):
    cfg, out = copy
    before = {n: (out / n).read_bytes() for n in TABLES}
    chunks = sorted((out / "chunks").glob("*.npz"))
    assert len(chunks) >= 3
    raw = chunks[0].read_bytes()
    chunks[0].write_bytes(raw[: len(raw) // 2])  # truncated archive
    raw = bytearray(chunks[1].read_bytes())
    with np.load(chunks[1]) as z:
        at = raw.find(z["damping"].tobytes()) + z["damping"].nbytes // 2
    raw[at] ^= 0x10  # a flipped bit inside a stored array: a bad CRC, still a valid float
    chunks[1].write_bytes(bytes(raw))
    with np.load(chunks[2]) as z:  # the right study, arrays of the wrong shape
        np.savez(chunks[2], damping=z["damping"][..., :1, :], frequency_hz=z["frequency_hz"],
                 study_hash=z["study_hash"])
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    assert "3 stored work file(s)" in res.output and "recomputed" in res.output
    for n in TABLES:
        assert (out / n).read_bytes() == before[n], n


# ------------------------------------------------------------------ found by a hostile trial


def test_a_lock_file_that_is_a_symbolic_link_is_never_written_through(copy, tmp_path):
    cfg, out = copy
    victim = tmp_path / "victim.txt"
    victim.write_text("mine")
    (out / ".mstd-bench.lock").unlink()
    (out / ".mstd-bench.lock").symlink_to(victim)
    for args in (["plot", out], ["verify", out], ["run", cfg, "--out", out]):
        res = invoke(*args)
        assert res.exit_code == 2 and "is a symbolic link" in res.output, res.output
    assert victim.read_text() == "mine"


def _edit_manifest(out, change):
    m = json.loads((out / "manifest.json").read_text())
    change(m)
    (out / "manifest.json").write_text(json.dumps(m))


MANIFEST_DAMAGE = {
    "no samples": (lambda m: m["config"]["signal"].pop("samples"),
                   "config.signal.samples is missing"),
    "samples as text": (lambda m: m["config"]["signal"].update(samples="200"),
                        "config.signal.samples is a JSON string, expected a JSON integer"),
    "no SNRs": (lambda m: m["config"]["sweep"].pop("snr_db"), "config.sweep.snr_db is missing"),
    "version true": (lambda m: m.update(format_version=True), "format_version is a JSON boolean"),
    "outputs a list": (lambda m: m.update(outputs=[]), "outputs is not an object"),
    "an output a number": (lambda m: m["outputs"].update({"summary.csv": 40}),
                           "outputs is not an object"),
    # the swept fields decide the key columns and the claims: a list would read as a sweep
    "axes a list": (lambda m: m["config"]["sweep"].update(axes=["samples"]),
                    "config.sweep.axes is a JSON array, expected a JSON object"),
    "noise a string": (lambda m: m["config"].update(noise="white"),
                       "config.noise is a JSON string, expected a JSON object"),
}


@pytest.mark.parametrize("command", ["plot", "verify", "compare"])
@pytest.mark.parametrize("damage", MANIFEST_DAMAGE)
def test_a_manifest_missing_what_readers_use_is_one_message(copy, damage, command):
    _, out = copy
    change, needle = MANIFEST_DAMAGE[damage]
    _edit_manifest(out, change)
    res = invoke(*([command, out, out] if command == "compare" else [command, out]))
    assert res.exit_code == 2 and needle in res.output, res.output
    assert res.output.count("\n") == 1


def _cell(path, row, col, value):
    table = pd.read_csv(path).astype(object)
    table.loc[row, col] = value
    table.to_csv(path, index=False)


def _duplicate(path):
    table = pd.read_csv(path)
    table.loc[1] = table.loc[0]
    table.to_csv(path, index=False)


@pytest.mark.parametrize(("name", "spoil", "needle"), [
    ("summary.csv", lambda p: _cell(p, 0, "method", ""), "column 'method' is empty"),
    ("differences.csv", lambda p: _cell(p, 0, "mode", ""), "column 'mode' is empty"),
    ("summary.csv", lambda p: _cell(p, 0, "columns", 60.5), "60.5 is not a count"),
    ("summary.csv", lambda p: _cell(p, 0, "realisations", 1e20), "1e+20 is not a count"),
    ("summary.csv", _duplicate, "row 3 repeats the key (snr_db=10.0, columns=80, method=era"),
])
@pytest.mark.parametrize("command", ["plot", "verify", "compare"])
def test_every_reader_refuses_a_bad_key_cell(copy, name, spoil, needle, command):
    _, out = copy
    spoil(out / name)
    if command == "compare" and name != "summary.csv":
        return  # compare reads the summary only
    res = invoke(*([command, out, out] if command == "compare" else [command, out]))
    assert res.exit_code == 2 and needle in res.output, res.output


@pytest.mark.parametrize("kind", ["device", "fifo", "elsewhere", "dangling"])
def test_a_work_file_that_is_not_a_regular_file_of_ours_is_recomputed(copy, tmp_path, kind,
                                                                       no_figures):
    cfg, out = copy
    before = {n: (out / n).read_bytes() for n in TABLES}
    chunk = sorted((out / "chunks").glob("*.npz"))[0]
    if kind == "elsewhere":
        target = tmp_path / "elsewhere.npz"
        target.write_bytes(chunk.read_bytes())
    else:
        target = {"device": Path("/dev/zero"), "dangling": tmp_path / "gone.npz",
                  "fifo": tmp_path / "fifo"}[kind]
        if kind == "fifo":
            os.mkfifo(target)
    chunk.unlink()
    chunk.symlink_to(target)
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    assert "1 stored work file(s)" in res.output and "recomputed" in res.output
    assert chunk.is_file() and not chunk.is_symlink()
    for n in TABLES:
        assert (out / n).read_bytes() == before[n], n


def test_a_directory_named_as_a_work_file_is_refused(copy):
    cfg, out = copy
    chunk = sorted((out / "chunks").glob("*.npz"))[0]
    chunk.unlink()
    chunk.mkdir()
    (chunk / "mine.txt").write_text("mine")
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 2 and f"{chunk} is a directory where the work file" in res.output
    assert (chunk / "mine.txt").read_text() == "mine"


def test_a_run_killed_before_its_manifest_can_be_rerun(tmp_path, no_figures):
    cfg = write(tmp_path, SMALL)
    out = tmp_path / "run"
    out.mkdir()
    (out / ".mstd-bench.lock").write_text("{}")
    (out / "chunks").mkdir()  # what a run of an earlier version could leave
    res = invoke("run", cfg, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output


def test_figures_land_in_a_relative_run_directory_after_a_change_of_directory(tmp_path,
                                                                              monkeypatch):
    """The worker processes are reused and keep the directory they were started in: the run
    directory is handed to them absolute, so the figures land beside the tables."""
    from bench import sweep

    first, second = tmp_path / "first", tmp_path / "second"
    first.mkdir()
    second.mkdir()
    monkeypatch.chdir(first)
    sweep.stop_workers()
    sweep.start_workers(2)  # the pool starts here
    monkeypatch.chdir(second)
    out = pipeline.run_study(parse_config(study_doc(columns=[60, 80], realisations=4)),
                             Path("run"), jobs=2)
    assert out.figures and all((second / "run" / p.name).is_file() for p in out.figures)
    assert not (first / "run").exists()
