"""One frame, three benchmarks: the sweep's, bench's and the camera path's figures for a level in one row."""
from compare.bench.path import reconcile
from compare.bench.report.doc import Doc


def sweep_case(method, n, center, low, high, loaded=0):
    return {"ok": True, "spec": {"method": method, "n": n, "group": "cost", "settings": {}, "size": [600, 600]},
            "rounds": 10, "under_load": loaded,
            "timing": {"render_s": {"center": center, "ci95": [low, high], "median": center, "min": low, "max": high},
                       "call_s": {"center": 4 * center, "median": 4 * center}}}


def bench_pair(method, n, median, loaded=None):
    pair = {"target": f"{method} vs peer-x at n = {n}", "ours": {"median": median, "min": median, "max": median},
            "ours_call": {"median": median}}
    return pair if loaded is None else {**pair, "machine_state": {"under_load": loaded}}


def path_case(method, n, center):
    return {"method": method, "n": n, "label": "cold", "size": [600, 600], "rounds": 10, "under_load": 3,
            "later_call": {"center": center, "ci95": [0.9 * center, 1.1 * center]}}


def test_a_level_measured_twice_is_one_row_saying_where_the_kept_spans_fall():
    records = [sweep_case("raster", 8, 0.037, 0.033, 0.041, loaded=1), sweep_case("trace", 4, 0.01, 0.009, 0.011)]
    benches = [{"size": [600, 600], "pairs": [bench_pair("raster", 8, 0.166, loaded=True)]}]
    path = [path_case("raster", 8, 0.039), path_case("march", 6, 0.1)]
    (row,) = reconcile.rows(records, benches, path)  # trace n = 4 and march n = 6: one benchmark each, no row
    assert (row["technique"], row["n"]) == ("raster", 8)
    assert row["against the sweep's span"] == "bench outside (x4.49); path inside (x1.05)"
    assert row["under load (sweep; bench; path)"] == "1/10; yes; 3/10"
    assert row["sweep call (one-shot)"] == "148 ms" and row["bench span (kept, still)"].startswith("166 ms")


def test_records_without_the_machine_state_say_not_recorded_and_nothing_twice_writes_no_section():
    records = [sweep_case("trace", 8, 0.02, 0.019, 0.022)]
    (row,) = reconcile.rows(records, [{"size": [600, 600], "pairs": [bench_pair("trace", 8, 0.021)]}])
    assert row["under load (sweep; bench; path)"] == "0/10; not recorded; -"
    assert row["against the sweep's span"] == "bench inside (x1.05)"
    doc = Doc()
    reconcile.section(doc, records, [{"size": [300, 300], "pairs": [bench_pair("trace", 8, 0.021)]}])
    assert reconcile.SECTION not in doc.markdown()  # another size: nothing measured twice
