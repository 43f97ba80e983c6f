"""compare.io.code_identity: the commit, whether the tree differs from it, and a hash of the sources."""
import subprocess

import pytest

from compare import io


def git(root, *command):
    subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@example.com", *command],
                   check=True, capture_output=True)


@pytest.fixture
def repository(tmp_path):
    (tmp_path / "renderers").mkdir()
    (tmp_path / "scenes" / "glsl").mkdir(parents=True)
    (tmp_path / "renderers" / "draw.py").write_text("X = 1\n")
    (tmp_path / "renderers" / "NOTES.md").write_text("notes\n")
    (tmp_path / "scenes" / "glsl" / "de.glsl").write_text("float de();\n")
    git(tmp_path, "init", "-q")
    git(tmp_path, "add", "-A")
    git(tmp_path, "commit", "-qm", "first")
    return tmp_path


def test_a_clean_tree_names_its_commit(repository):
    code = io.code_identity(repository)
    head = subprocess.run(["git", "-C", str(repository), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert code["commit"] == head.strip() and code["dirty"] is False
    assert io.code_version(code).startswith(head[:12]) and "+dirty" not in io.code_version(code)


def test_a_source_change_changes_the_version_and_a_note_only_dirties_the_tree(repository):
    before = io.code_identity(repository)
    (repository / "renderers" / "NOTES.md").write_text("more notes\n")
    notes = io.code_identity(repository)
    assert notes["dirty"] is True and notes["sources_sha256"] == before["sources_sha256"]
    (repository / "scenes" / "glsl" / "de.glsl").write_text("float de(vec3 p);\n")
    changed = io.code_identity(repository)
    assert changed["sources_sha256"] != before["sources_sha256"]
    assert len({io.code_version(c) for c in (before, notes, changed)}) == 3
    git(repository, "commit", "-qam", "second")
    assert io.code_identity(repository)["commit"] != before["commit"]


def test_without_git_the_sources_still_say_which_code(tmp_path):
    (tmp_path / "renderers").mkdir()
    (tmp_path / "renderers" / "draw.py").write_text("X = 1\n")
    code = io.code_identity(tmp_path)
    assert code["commit"] is None and code["dirty"] is None
    assert io.code_version(code).startswith("no-git/src:")
    assert io.code_version(None) == "unknown"


def test_records_carry_the_code_through_machine():
    assert io.code_of({"machine": io.machine()}) == io.code_identity()
    assert io.code_of({"code": {"sources_sha256": "ab"}, "machine": {}}) == {"sources_sha256": "ab"}


def test_git_is_asked_to_take_no_optional_lock(repository, monkeypatch):
    """A case killed while `git status` refreshed the index left .git/index.lock behind in the checkout; git is
    run with GIT_OPTIONAL_LOCKS=0, so status never takes it."""
    seen = []
    run = subprocess.run

    def spy(command, **kwargs):
        seen.append(kwargs.get("env") or {})
        return run(command, **kwargs)

    monkeypatch.setattr(io.subprocess, "run", spy)
    (repository / "renderers" / "draw.py").touch()  # a stat change: the index would be refreshed
    assert io.code_identity(repository)["dirty"] is False
    assert seen and all(env.get("GIT_OPTIONAL_LOCKS") == "0" for env in seen)
    assert not (repository / ".git" / "index.lock").exists()


def test_an_untracked_file_changes_no_case_id_and_a_modified_tracked_one_does(repository):
    """As `git describe --dirty` counts it: a resumed sweep, or one on Dask workers whose checkouts hold other
    scratch files, must find the same case ids."""
    from compare.bench.runs import sweep

    spec = {"method": "raster", "n": 1, "size": [8, 8]}
    before = io.code_identity(repository)
    (repository / "notes.txt").write_text("scratch\n")
    (repository / "renderers" / "scratch.py").write_text("Y = 2\n")  # a source file, but not one git tracks
    (repository / "scenes" / "glsl" / "try.glsl").write_text("float try();\n")
    untracked = io.code_identity(repository)
    assert untracked == before and untracked["dirty"] is False
    assert sweep.case_id(spec, untracked) == sweep.case_id(spec, before)
    (repository / "renderers" / "draw.py").write_text("X = 2\n")
    modified = io.code_identity(repository)
    assert modified["dirty"] is True and modified["sources_sha256"] != before["sources_sha256"]
    assert sweep.case_id(spec, modified) != sweep.case_id(spec, before)
    git(repository, "add", "renderers/scratch.py")  # staged: tracked from now on
    staged = io.code_identity(repository)
    assert staged["dirty"] is True and staged["sources_sha256"] != modified["sources_sha256"]


def test_the_source_hash_of_a_clean_checkout_is_the_hash_of_every_source_file(repository):
    """Tracked or not, a clean checkout's sources hash as they did without git, so its case ids stay as they were."""
    assert io.code_identity(repository)["sources_sha256"] == io.sources_sha256(repository)
