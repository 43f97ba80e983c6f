"""Which versions of the code a report's records come from (:func:`code_versions`), and the refusal to mix them
(:func:`refuse_mixed`): every input of a report carries its code (:func:`compare.io.code_identity`), each sweep
run its own, a bench or effects record its machine's, and the report's own renders run on the code here now. A
report holds one version unless told ``--mixed``; either way it names what it holds.
"""
from __future__ import annotations

from collections import Counter

from ...io import code_identity, code_of, code_version
from . import sweep as sweeps


def code_versions(runs, benches=(), effects_record=None, path_runs=(), crossover_runs=()) -> dict:
    """``{code version: [what holds it]}`` over a report's inputs (sweep runs, bench.json records, the
    effects record, camera-path runs, the crossover grid's runs) and the renders the report makes itself, with the
    code here now."""
    held = {}
    for version, count in Counter(code_version(run.get("code")) for run in runs).items():
        held[version] = [f"{count} sweep runs"]
    for version, count in Counter(code_version(run.get("code")) for run in path_runs).items():
        held.setdefault(version, []).append(f"{count} camera-path runs")
    for version, count in Counter(code_version(run.get("code")) for run in crossover_runs).items():
        held.setdefault(version, []).append(f"{count} crossover runs")
    for k, record in enumerate(benches, 1):
        held.setdefault(code_version(code_of(record)), []).append(f"bench.json {k}")
    if effects_record is not None:
        held.setdefault(code_version(code_of(effects_record)), []).append("the effects record")
    held.setdefault(code_version(code_identity()), []).append("this run's renders")
    return held


def check_inputs(sweep_dir, benches=(), effects_path=None, mixed: bool = False, path_runs=(),
                 crossover_dir=None) -> None:
    """Refuse (:func:`refuse_mixed`) a report whose sweep folder, bench, effects, camera-path records or crossover
    folder hold another version of the code than this one, before anything runs."""
    from . import record_files

    effects_record = record_files.read_effects(effects_path) if effects_path else None
    crossover_runs = [r for r in sweeps.load(crossover_dir) if not r.get("priming")] if crossover_dir else ()
    refuse_mixed(code_versions(sweeps.load(sweep_dir), benches, effects_record, path_runs, crossover_runs), mixed)


def refuse_mixed(held: dict, mixed: bool) -> None:
    """ValueError (one line, naming each version and the fix) when ``held`` has two versions, unless ``mixed``."""
    if len(held) > 1 and not mixed:
        raise ValueError(f"the report's records come from {len(held)} versions of the code ("
                         + "; ".join(f"{version}: {', '.join(what)}" for version, what in held.items())
                         + "): pass --mixed to report them together, or --sweep a new folder to measure them all "
                           "under this code")


def code_sentence(held: dict) -> str:
    """Which code versions the report holds, in words."""
    what = "the git commit (+dirty where the tree differed from it) and a hash of the renderer and scene sources"
    if len(held) == 1:
        (version, parts), = held.items()
        return f"Code: one version, `{version}` ({what}), for {', '.join(parts)}."
    return (f"Code: {len(held)} versions ({what}), reported together as asked (`--mixed`): "
            + "; ".join(f"`{version}` for {', '.join(parts)}" for version, parts in held.items()) + ".")
