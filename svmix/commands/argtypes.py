"""argparse types and helpers shared by the subcommands: a bad value becomes argparse's own
one-line error naming the flag (see svmix.commands.common.OneLineParser)."""

from __future__ import annotations

import argparse
import json
from typing import Any


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{v} is invalid: must be an integer >= {low}")
        return v
    parse.__name__ = f"int>={low}"
    return parse


positive_int = _int_at_least(1)
nonnegative_int = _int_at_least(0)


def explicit_flags(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """The dests given on the command line ``argv`` (a subcommand's own arguments), told
    apart from defaults by parsing again with every default suppressed."""
    saved = [(a, a.default) for a in parser._actions]
    try:
        for a, _ in saved:
            a.default = argparse.SUPPRESS
        ns, _ = parser.parse_known_args(argv)
    finally:
        for a, d in saved:
            a.default = d
    return set(vars(ns))


class DefaultsFormatter(argparse.HelpFormatter):
    """--help shows each option's default, unless its help already names one or there is
    none to show (None, False, an empty list)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if ("default" in text or d is None or d is False or d == [] or d is argparse.SUPPRESS
                or not action.option_strings):
            return text
        shown = ",".join(map(str, d)) if isinstance(d, (list, tuple)) else d
        return f"{text} (default: {shown})" if text else f"(default: {shown})"


def seed_list(text: str) -> list[int]:
    """'0-9', '0,3,7' or '0-4,8' -> sorted distinct seeds (integers >= 0)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a seed list (write e.g. 0-9, 0,3,7 or 0-4,8)") from None
        if a < 0 or b < a:
            raise argparse.ArgumentTypeError(
                f"{part!r} is invalid: a range is low-high with 0 <= low <= high")
        seeds.extend(range(a, b + 1))
    if len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"{text!r} names a seed twice")
    return sorted(seeds)


def field_overrides(items: list[str]) -> dict[str, Any]:
    """--set FIELD=VALUE items as a dict; each VALUE is read as JSON (true, 9.4, "x"), or
    kept as text where it is not JSON."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set {item!r} is invalid: expected FIELD=VALUE")
        try:
            out[key] = json.loads(val)
        except json.JSONDecodeError:
            out[key] = val
    return out
