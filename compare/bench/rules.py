"""The verdict rules as data: ``rules.toml`` beside this module, read once, and its hash. Every margin, alpha and
threshold a verdict of the report uses is in that one file; :data:`RULES_SHA256` (the file's bytes) is printed by
the report and carried by every sweep record, so the rule that judged a run is known and a changed rule shows in
git.
"""
from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path

PATH = Path(__file__).with_name("rules.toml")
_BYTES = PATH.read_bytes()
RULES_SHA256 = hashlib.sha256(_BYTES).hexdigest()
RULES = tomllib.loads(_BYTES.decode())

PROCESSES = RULES["sampling"]["processes"]
QUICK_PROCESSES = RULES["sampling"]["quick_processes"]
REPEATS = RULES["sampling"]["repeats"]
WARMUP = RULES["sampling"]["warmup"]
ALPHA = RULES["tests"]["alpha"]
LEVEL = RULES["tests"]["level"]
MARGIN = RULES["tests"]["equivalence_margin"]
LOAD_PER_CORE = RULES["machine"]["load_per_core"]
MARGINAL = RULES["claims"]["marginal"]
MODULO_HOLDS = RULES["claims"]["modulo_holds"]
MODULO_IN_PART = RULES["claims"]["modulo_in_part"]
BUDGET_MISMATCH_PCT = RULES["error_budget"]["mismatch_pct"]
BUDGET_DEPTH_REL_P99 = RULES["error_budget"]["depth_rel_p99"]


def identity() -> dict:
    """What a record carries: the rules file's name and sha256."""
    return {"file": "compare/bench/rules.toml", "sha256": RULES_SHA256}
CROSSOVER = RULES["crossover"]
FIT_MIN_LEVELS = RULES["fits"]["min_levels"]
REALTIME = RULES["realtime"]
