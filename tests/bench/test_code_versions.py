"""Records know their code: a resumed sweep reruns what another version measured, and the report
refuses to mix versions unless told --mixed."""
import json

import pytest

from compare import cli
from compare.bench.report import writer as report
from compare.bench.runs import code_versions as versions
from compare.bench.runs import sweep
from compare.io import code_identity, code_version


def tiny_specs():
    return [{"group": "custom", "method": "march", "n": n, "size": [16, 16], "settings": {}, "repeats": 1,
             "warmup": 0, "error_samples": 20} for n in (0, 1)]


def another_code():
    return {**code_identity(), "sources_sha256": "0" * 64}


@pytest.mark.gl
def test_a_sweep_resumed_after_a_code_change_reruns_and_mixed_reuses(tmp_path, monkeypatch):
    first = sweep.sweep(tmp_path, tiny_specs(), progress=False, rounds=1)
    assert all(r["ok"] and r["code"] == code_identity() for r in first)
    assert len(sweep.sweep(tmp_path, tiny_specs(), progress=False, rounds=1)) == 2  # same code: nothing reruns
    monkeypatch.setattr(sweep, "code_identity", another_code)
    second = sweep.sweep(tmp_path, tiny_specs(), progress=False, rounds=1)
    assert len(second) == 2 and all(r["code"] == another_code() for r in second)  # every case ran again
    assert {r["case_id"] for r in second}.isdisjoint(r["case_id"] for r in first)
    assert len(sweep.load(tmp_path)) == 4
    mixed = sweep.sweep(tmp_path, tiny_specs(), progress=False, rounds=1, mixed=True)
    assert len(mixed) == 4 and len(sweep.load(tmp_path)) == 4  # mixed: finished runs of any version count
    pooled = sweep.aggregate(mixed)
    assert len(pooled) == 2 and all(len(p["codes"]) == 2 for p in pooled)


def run_record(code):
    return {"case_id": "x", "round": 0, "ok": False, "error": "x", "code": code,
            "spec": {"group": "cost", "method": "march", "n": 0, "size": [8, 8], "settings": {}}}


def test_the_report_names_each_version_and_refuses_two_unless_mixed(tmp_path):
    ours, theirs = code_version(code_identity()), code_version(another_code())
    held = versions.code_versions([run_record(code_identity()), run_record(another_code())],
                                benches=[{"machine": {"code": another_code()}}])
    assert held == {ours: ["1 sweep runs", "this run's renders"], theirs: ["1 sweep runs", "bench.json 1"]}
    with pytest.raises(ValueError, match="2 versions of the code .*--mixed"):
        versions.refuse_mixed(held, mixed=False)
    versions.refuse_mixed(held, mixed=True)
    assert ours in versions.code_sentence(held) and theirs in versions.code_sentence(held)
    one = versions.code_versions([run_record(code_identity())])
    versions.refuse_mixed(one, mixed=False)
    assert versions.code_sentence(one).startswith(f"Code: one version, `{ours}`")
    # build refuses before it writes anything
    (tmp_path / "fold.gif").write_bytes(b"GIF89a")
    (tmp_path / "out").mkdir()
    with pytest.raises(ValueError, match="--mixed"):
        report.build([run_record(another_code())], {}, tmp_path / "out", quick=True, animation=tmp_path / "fold.gif")
    assert not list((tmp_path / "out").iterdir())


def write_sweep(folder, code):
    folder.mkdir()
    (folder / sweep.RESULTS).write_text(json.dumps(run_record(code)) + "\n")
    (folder / sweep.MACHINE).write_text(json.dumps({"code": code}))


def test_the_report_command_refuses_mixed_records_in_one_line_and_writes_nothing(tmp_path, capsys):
    write_sweep(tmp_path / "sweep", another_code())
    code = cli.main(["report", "--quick", "--sweep", str(tmp_path / "sweep"), "--reports", str(tmp_path / "reports")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--mixed" in err[0] and code_version(another_code()) in err[0]
    assert not (tmp_path / "reports").exists() and len(sweep.load(tmp_path / "sweep")) == 1


def test_the_report_command_takes_mixed_records_with_mixed(tmp_path, monkeypatch):
    from compare.demo import animation

    write_sweep(tmp_path / "sweep", another_code())
    asked = {}
    monkeypatch.setattr(animation, "make_animation", lambda path, **kw: path.write_bytes(b"GIF89a"))
    monkeypatch.setattr(report, "write", lambda sweep_dir, target, quick, gif, **kw: asked.update(kw, gif=gif) or target)
    monkeypatch.setattr(cli.a, "need_gl", lambda: None)
    assert cli.main(["report", "--quick", "--mixed", "--sweep", str(tmp_path / "sweep"),
                     "--reports", str(tmp_path / "reports")]) == 0
    assert asked["mixed"] is True and asked["gif"].name == "fold.gif"
