"""The claim protocol: every seed claim and every hard case is one :class:`Claim`, gathered in the one registry,
:data:`compare.bench.claims.registry.REGISTRY`, which the report and ``python -m compare hardcases`` iterate.
A verdict is a function of the figures' JSON form (``nan`` -> None, ``inf`` -> ``"inf"``), so a stored record
gets the very verdict the live run printed; :func:`number` reads a figure back.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from ...io import jsonable
from ...stats import NOT_DECIDED

HOLDS, IN_PART, DOES_NOT_HOLD = "holds", "holds in part", "does not hold"
# A timed rule whose corrected test decides neither way says so (stats' NOT_DECIDED): the run cannot carry it.
SEED_OUTCOMES = (HOLDS, IN_PART, DOES_NOT_HOLD)
TIMED_OUTCOMES = (*SEED_OUTCOMES, NOT_DECIDED)
AS_EXPECTED, NOT_AS_EXPECTED = "as expected", "NOT as expected"
CASE_OUTCOMES = (AS_EXPECTED, NOT_AS_EXPECTED)
NOT_MEASURED = "not measured"

# What a claim is measured from (its ``source``), and what the report's sections are called.
RENDERS, SWEEP, EFFECTS, PATH = "renders", "sweep records", "effects record", "camera-path record"
CLAIMS_SECTION, HARD_CASES_SECTION = "The seeds' claims, measured", "Hard cases"
# Claims that hold by how the counters are built (a ray counted per ray cast): their numbers are facts, no verdict.
FACTS_SECTION = "Counts that hold by construction"
REPORT, EFFECTS_COMMAND, HARDCASES = "python -m compare report", "python -m compare effects", "python -m compare hardcases"


def number(x) -> float:
    """A figure from the JSON form: None (a nan) -> nan, ``"inf"`` -> inf.

    Comparisons with nan are False, so a figure that could not be measured
    never confirms a rule.
    """
    return math.nan if x is None else float(x)


class Measured(NamedTuple):
    """What a claim's measuring function returns: its figures, the headline figure in words, a picture."""

    numbers: dict
    figure: str
    image: np.ndarray | None = None


@dataclass(frozen=True)
class Inputs:
    """What claims are measured from: ``quick`` (smaller renders), pooled sweep ``records``, the
    ``effects`` record, the camera path's ``path`` summaries (:func:`compare.bench.path.summary.summarise`)
    and ``out_dir`` (where a claim's picture goes; None: no pictures)."""

    quick: bool = False
    records: list | None = None
    effects: dict | None = None
    out_dir: Path | None = None
    path: list | None = None

    def picture(self, name: str) -> Path | None:
        """Where a claim writes its picture ``name``, or None when pictures are not wanted."""
        return None if self.out_dir is None else Path(self.out_dir) / name


@dataclass(frozen=True)
class Claim:
    """One claim or hard case: what is said, the rule, how it is measured and judged, where it shows.

    A claim carries what is said (the seed's words, or what a hard case expects), the *rule* in words, how it
    is measured (a function of the :class:`Inputs` that returns :class:`Measured` figures), the verdict the
    rule gives on those figures, the command that measures it and the section that shows it.

    Attributes
    ----------
    name : str
        Unique in the registry; a hard case's PNG is named after it.
    seed : str
        The seed it quotes ("000", "001", "000, 001"); "" for a hard case.
    words : str
        The seed's words, or what the hard case expects.
    rule : str
        How the verdict is decided, in words.
    source : str
        What it is measured from: RENDERS, SWEEP, EFFECTS or PATH.
    measure : callable
        ``measure(inputs) -> Measured``.
    judge : callable
        ``judge(numbers) -> str``, one of ``outcomes``, on the figures' JSON form.
    command, section : str
        The command that measures it and the section (report or ``hardcases`` index) that shows it.
    outcomes : tuple of str
        The verdicts ``judge`` can give.
    fix : str
        A hard case's setting that fixes it ("" for a seed claim).
    """

    name: str
    seed: str
    words: str
    rule: str
    source: str
    measure: Callable[[Inputs], Measured]
    judge: Callable[[dict], str]
    command: str = REPORT
    section: str = CLAIMS_SECTION
    outcomes: tuple = SEED_OUTCOMES
    fix: str = ""

    def verdict(self, numbers: dict) -> str:
        """The rule's verdict on ``numbers`` (live, or as read back from JSON)."""
        found = self.judge(jsonable(numbers))
        if found not in self.outcomes:
            raise ValueError(f"claim {self.name!r} judged {found!r}: its rule may only say {self.outcomes}")
        return found

    def row(self, measured: Measured) -> dict:
        """The claim's row for a measurement: what is said, the rule, the verdict and the figures."""
        return {**self._said(), "verdict": self.verdict(measured.numbers), "figure": measured.figure,
                "numbers": measured.numbers, "image": measured.image}

    def run(self, inputs: Inputs) -> dict:
        """Measure and judge; a claim that cannot be measured from ``inputs`` says why, as ``not measured``."""
        missing = {SWEEP: inputs.records is None and "no sweep records",
                   EFFECTS: inputs.effects is None and "no effects record",
                   PATH: not inputs.path and "no camera-path record: run `python -m compare path`, then "
                                             "`python -m compare report --path out/path`"}.get(self.source)
        if missing:
            return self.unmeasured(missing)
        try:
            measured = self.measure(inputs)
        except Exception as error:  # reported in the row, not hidden: the rest still get measured
            why = f"{type(error).__name__}: {error}"
            return self.unmeasured(f"the effects record lacks what it needs ({why})" if self.source == EFFECTS else why)
        return self.row(measured)

    def unmeasured(self, why: str) -> dict:
        """The row of a claim that could not be measured."""
        return {**self._said(), "verdict": NOT_MEASURED, "figure": why, "numbers": {}, "image": None}

    def _said(self) -> dict:
        return {"name": self.name, "seed": self.seed, "claim": self.words, "rule": self.rule, "fix": self.fix,
                "source": self.source, "command": self.command, "section": self.section}


def expected(holds: Callable[[dict], bool]) -> Callable[[dict], str]:
    """A hard case's judge from its test ``holds(numbers) -> bool``."""
    return lambda numbers: AS_EXPECTED if bool(holds(numbers)) else NOT_AS_EXPECTED
