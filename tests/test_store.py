"""Run-directory provenance."""

import subprocess

from bench.store import git_state


def test_git_state_ignores_regenerated_results(tmp_path, monkeypatch):
    """Regenerating results/ (the tool's own outputs) must not mark the code as dirty."""
    def git(*args):
        subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args],
                       cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "summary.csv").write_text("a\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "init")
    monkeypatch.chdir(tmp_path)
    assert git_state()["dirty"] is False
    (tmp_path / "results" / "summary.csv").write_text("b\n")
    assert git_state()["dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    assert git_state()["dirty"] is True
