"""Settings declared once, as data: each renderer's ``SETTINGS`` is a tuple of :class:`Setting`, and
:func:`validate` turns a declaration into the checks of its ``check_settings``. The command line
(``compare.cli.args``) and the demo's query parser (``compare.demo.params``) build their options and refusals
from the same objects, so a range or a default is written in one place and every refusal quotes the same words
(:meth:`Setting.describe`). Rules that tie two settings together (near below far, a fixed step only with fixed
stepping) stay code in the renderer.
"""
from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass

# A whole number as typed: at most 12 digits, so no text turns into a huge int before the range check.
_WHOLE_TEXT = re.compile(r"[+-]?\d{1,12}")


@dataclass(frozen=True)
class Setting:
    """One setting of a renderer.

    Parameters
    ----------
    name : str
        Keyword of ``render`` and ``check_settings`` (the command line's flag is
        ``--`` plus the name with ``-`` for ``_``).
    kind : {int, float, str, bool}
        The value's type; ints refuse floats and bools, floats refuse bools.
    default
        The value when the setting is not given; None where the renderer works
        it out per scene (``default_text`` then says how).
    help : str
        What the setting does, in a few words.
    low, high : float, optional
        Bounds of a number (None: unbounded on that side).
    low_open, high_open : bool
        Whether the bound itself is refused.
    choices : tuple
        The only values allowed (str settings, or ints with a fixed set).
    none : bool
        Whether None is accepted, meaning the default.
    default_text : str
        How a None default is worked out (e.g. "all cores").
    effects : tuple of str
        The effects (``scenes.effects.NAMES``) that use it; empty for a setting
        of every scene.
    cli : bool
        Whether the command line offers it as a flag.
    """

    name: str
    kind: type
    default: object
    help: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    none: bool = False
    default_text: str = ""
    effects: tuple = ()
    cli: bool = True

    @property
    def flag(self) -> str:
        """The command line's spelling: ``--max-steps`` for ``max_steps``."""
        return "--" + self.name.replace("_", "-")

    def describe(self) -> str:
        """What a value must be, with the default: the words every refusal and ``--help`` quote."""
        return f"{self._span()} ({self._default()})"

    def _default(self) -> str:
        if self.default_text:
            return f"default: {self.default_text}"
        return f"default {_show(self.default)}"

    def _span(self) -> str:
        if self.choices:
            return "one of " + ", ".join(_show(c) for c in self.choices)
        if self.kind is bool:
            return "True, False or None" if self.none else "True or False"
        if self.kind is str:
            return "a string"
        if self.kind is int:
            if self.high is None:
                return f"a whole number >= {self.low:,}"
            return f"a whole number from {self.low:,} to {self.high:,}"
        if self.low == 0 and self.low_open:
            head = "a positive number"
        elif self.low is None:
            head = "a number"
        elif self.high is None:
            return f"a number {'>' if self.low_open else '>='} {_show(self.low)}"
        else:
            head = f"a number {'above' if self.low_open else 'from'} {_show(self.low)}"
        if self.high is None:
            return head
        if head.startswith("a number from"):
            to = " to below" if self.high_open else " to"
        else:
            to = " below" if self.high_open else " up to"
        return f"{head}{to} {_show(self.high)}"

    def refusal(self, value, label: str | None = None) -> str:
        """The one-line refusal of ``value``: what it must be, the default, and what was given."""
        return f"{label or self.name} must be {self.describe()}, got {shown(value)}"

    def check(self, value, label: str | None = None):
        """``value`` validated and converted to :attr:`kind` (None to the default where allowed)."""
        if value is None and self.none:
            return self.default
        if not self._fits(value):
            raise ValueError(self.refusal(value, label))
        return self.kind(value)

    def _fits(self, value) -> bool:
        if self.kind is bool:
            return isinstance(value, bool)
        if self.kind is str:
            return isinstance(value, str) and (not self.choices or value in self.choices)
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return False
        if self.kind is int and not isinstance(value, numbers.Integral):
            return False
        if self.choices:
            return value in self.choices
        if not math.isfinite(value):
            return False
        above = self.low is None or (value > self.low if self.low_open else value >= self.low)
        below = self.high is None or (value < self.high if self.high_open else value <= self.high)
        return above and below

    def parse(self, text: str, label: str | None = None):
        """A value typed as text (the command line, a query string), checked like :meth:`check`."""
        if self.kind is str:
            return self.check(text, label)
        if self.kind is bool:
            words = {"true": True, "false": False}
            if text.strip().lower() not in words:
                raise ValueError(self.refusal(text, label))
            return words[text.strip().lower()]
        try:
            if self.kind is int:
                if not _WHOLE_TEXT.fullmatch(text.strip()):
                    raise ValueError
                value = int(text)
            else:
                value = float(text)
        except ValueError:
            raise ValueError(self.refusal(text, label)) from None
        return self.check(value, label)


def shown(value, limit: int = 60) -> str:
    """``repr(value)`` as a message echoes what was typed: cropped past ``limit`` characters, saying how long."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text):,} characters)"


def _show(value) -> str:
    """A value as the messages print it: 10,000,000, 0.01, 1e+30, planes."""
    if isinstance(value, bool) or isinstance(value, str):
        return str(value)
    if isinstance(value, numbers.Integral):
        return f"{value:,}"
    return f"{value:g}"


def validate(declaration, given: dict, owner: str) -> dict:
    """``given`` checked against ``declaration``, every setting present (defaults filled in).

    Raises ValueError naming an unknown setting and the known ones, or the
    first setting whose value does not fit (:meth:`Setting.refusal`).
    """
    names = [s.name for s in declaration]
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise ValueError(f"{owner} has no such setting {unknown[0]!r}: use {', '.join(names) or 'none'}")
    return {s.name: s.check(given[s.name]) if s.name in given else s.default for s in declaration}


def defaults(declaration) -> dict:
    """``{name: default}`` of a declaration."""
    return {s.name: s.default for s in declaration}


def find(declaration, name: str) -> Setting:
    """The setting called ``name``; KeyError naming the known ones otherwise."""
    for setting in declaration:
        if setting.name == name:
            return setting
    raise KeyError(f"no setting {name!r}: the declaration has {', '.join(s.name for s in declaration)}")
