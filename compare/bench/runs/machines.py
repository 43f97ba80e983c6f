"""A report of several machines: the runs split by machine (:func:`split`) before anything is pooled or compared,
every ratio, crossover and verdict inside one machine, and the machines side by side (:func:`section`). With one
machine :func:`split` hands back the same runs and folder machine, and there is no machines section.
"""
from __future__ import annotations

from renderers import OURS
from renderers.registry import PEER_OF

from ...stats import FASTER, SLOWER
from ..report import costs, plots, verdicts
from ..report.doc import timing_cell
from . import sweep as sweeps

SECTION = "Machines, side by side"
# The machine of runs that name none: the one that ran the local sweep (its folder's machine.json).
LOCAL = "this sweep's machine"


def label_of(run: dict) -> str:
    return (run.get("machine") or {}).get("label") or LOCAL


def split(runs: list[dict], folder_machine: dict) -> dict[str, dict]:
    """``{label: {"machine": dict, "runs": [...]}}``: the local machine first (where it ran any), then each
    worker's machine in the order its first run came back. A worker's machine is the folder's ``machine.json``
    (its date) overlaid with what the worker's runs say of theirs (CPU, cores, GL renderer, GPUs, label).

    A run made on a Dask worker names its machine (``run["machine"]``, with its ``label``:
    :func:`compare.io.machine_label`); a run of the local sweep names none and belongs to the folder's machine."""
    groups: dict[str, dict] = {}
    if any(label_of(r) == LOCAL for r in runs) or not runs:
        groups[LOCAL] = {"machine": folder_machine, "runs": []}
    for run in runs:
        label = label_of(run)
        if label not in groups:
            groups[label] = {"machine": {**folder_machine, **run["machine"]}, "runs": []}
        groups[label]["runs"].append(run)
    return groups


def load_folder(folder) -> list[dict]:
    """The runs of another machine's finished sweep folder (``report --machines DIR``), each naming its machine: its
    own where a worker made it, else the folder's ``machine.json`` labelled with the folder's path."""
    from pathlib import Path

    from . import record_files

    folder = Path(folder)
    mine = {**record_files.read_machine(folder, sweeps.MACHINE), "label": str(folder)}
    mine = {k: v for k, v in mine.items() if k not in ("code", "date")}
    return [run if run.get("machine") else {**run, "machine": mine} for run in sweeps.load(folder)]


def _name(k: int, label: str) -> str:
    return f"machine {k} ({label})"


def _gl(machine: dict) -> str:
    gl = machine.get("gl") or {}
    return gl.get("GL_RENDERER") or gl.get("error") or "-"


def _fps(record) -> str:
    """One over the span's median, with one over its interval's ends."""
    t = record["timing"]["render_s"]
    low, high = t.get("ci95") or (t["min"], t["max"])
    return f"{1 / t['median']:.3g} fps [{1 / high:.3g}-{1 / low:.3g}]"


def _peer_rows(records) -> list[tuple[dict, dict]]:
    """(peer, ours) pairs of one machine's pooled records: each peer case beside ours at its level and size."""
    pairs = []
    for peer in (r for r in records if r.get("ok") and r["spec"].get("group") == "peers"):
        ours = [o for o in records if o.get("ok") and o["spec"].get("group") == "cost"
                and o["spec"]["method"] == PEER_OF.get(peer["spec"]["method"]) and not o["spec"].get("settings")
                and o["spec"]["n"] == peer["spec"]["n"] and o["spec"]["size"] == peer["spec"]["size"]]
        if ours:
            pairs.append((peer, ours[0]))
    return pairs


def pooled(groups: dict[str, dict]) -> dict[str, list[dict]]:
    """Each machine's runs pooled on their own (:func:`compare.bench.runs.sweep.aggregate`), once per group (kept in it
    as ``pooled``: the bootstrap is the slow part of a report)."""
    for group in groups.values():
        if "pooled" not in group:
            group["pooled"] = sweeps.aggregate(group["runs"])
    return {label: group["pooled"] for label, group in groups.items()}


def crossover_rows(by_machine: dict[str, list[dict]]) -> list[list]:
    """Per machine, march against each mesh method on total and on render time, from that machine's records."""
    return [[_name(k, label), key, *(costs.sentence(costs.crossover(records, m, key, decisions=verdicts.of(records)), m)
                                         for m in costs.OUR_MESH_METHODS)]
            for k, (label, records) in enumerate(by_machine.items(), 1) for key in ("total_s", "render_s")]


def findings(groups: dict[str, dict]) -> list[tuple[str, str]]:
    """One sentence per machine past the first: its crossovers on total time, from its own records."""
    if len(groups) < 2:
        return []
    out = []
    for k, (label, records) in enumerate(pooled(groups).items(), 1):
        if k == 1:
            continue
        parts = [costs.sentence(costs.crossover(records, m, "total_s", decisions=verdicts.of(records)), m) for m in costs.OUR_MESH_METHODS]
        out.append((f"On {_name(k, label)}, on total time: " + "; ".join(parts) + ".", SECTION))
    return out


def section(doc, groups: dict[str, dict], out_dir) -> None:
    """The machines side by side: what each is, its headline figures with intervals, its crossovers and its
    peers, every figure from its own records."""
    by_machine = pooled(groups)
    names = [_name(k, label) for k, label in enumerate(groups, 1)]
    doc.h(SECTION)
    doc.p(f"These records come from {len(groups)} machines. Each machine's runs are pooled and compared only with "
          f"its own: no ratio, crossover or verdict in this report mixes two machines. The sections above show "
          f"{names[0]}; this one sets every machine's headline figures side by side, each with its bootstrap 95% "
          f"interval.")
    doc.table(["machine", "CPU", "cores", "GL renderer", "GPUs", "runs (ok / failed)"],
              [[name, g["machine"].get("cpu", "-"), g["machine"].get("cores", "-"), _gl(g["machine"]),
                ", ".join(g["machine"].get("gpus") or []) or "none",
                f"{sum(1 for r in g['runs'] if r.get('ok'))} / {sum(1 for r in g['runs'] if not r.get('ok'))}"]
               for name, g in zip(names, groups.values())])
    rows = []
    for method in OURS:
        cases = {label: {r["spec"]["n"]: r for r in costs.default_cases(records, method)}
                 for label, records in by_machine.items()}
        for n in sorted({n for found in cases.values() for n in found}):
            cells = []
            for found in cases.values():
                r = found.get(n)
                cells += [timing_cell(r, "render_s"), timing_cell(r, "total_s"), _fps(r)] if r else ["-", "-", "-"]
            rows.append([method, n, *cells])
    if rows:
        doc.table(["method", "n", *(f"{name}: {what}" for name in names
                                     for what in ("render (span)", "total (setup + span)", "1 / span"))], rows)
        plot_machines(by_machine, names, out_dir / "machines.png")
        doc.img("machines.png", "render and total time against n, machine by machine")
    doc.table(["machine", "time", *(f"march against {m}" for m in costs.OUR_MESH_METHODS)], crossover_rows(by_machine))
    peers = []
    for name, records in zip(names, by_machine.values()):
        for peer, ours in _peer_rows(records):
            verdict = verdicts.of(records).get(ours, peer, "render_s")["verdict"]  # the machine's own family
            peers.append([name, peer["spec"]["method"], ", ".join(f"{k}={v}" for k, v in peer["spec"]["settings"].items())
                          or "default", ours["spec"]["method"], timing_cell(peer, "render_s"),
                          timing_cell(ours, "render_s"),
                          f"{peer['timing']['render_s']['median'] / ours['timing']['render_s']['median']:.2f}x",
                          {FASTER: "ours faster", SLOWER: "peer faster"}.get(verdict, verdict)])
    if peers:
        doc.table(["machine", "peer", "setting", "ours", "peer render", "ours render", "peer / ours", "verdict"],
                  peers)


def plot_machines(by_machine: dict[str, list[dict]], names: list[str], path) -> None:
    """Render and total time against n, one marker and line style per machine, one colour per technique."""
    styles = ("o-", "s--", "^:", "D-.", "v-", "P--")

    def draw(fig):
        for col, key in enumerate(("render_s", "total_s"), 1):
            ax = fig.add_subplot(1, 2, col)
            for k, (name, records) in enumerate(zip(names, by_machine.values())):
                for method, color in plots.COLORS.items():
                    rows = costs.series(records, method, key)
                    if rows:
                        plots._errorbars(ax, rows, color, f"{method}, {name}", fmt=styles[k % len(styles)])
            ax.set_yscale("log")
            ax.set_xlabel("level n")
            ax.set_ylabel(f"{key} (median, 95% CI; s)")
            ax.legend(fontsize=6)
    plots.figure(path, draw, (11, 4.4))
