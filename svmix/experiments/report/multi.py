"""`svmix report DIR DIR ...`: several runs dirs (e.g. one per preset) side by side.

Each dir gets its full report, claims included, in OUT/<label>/; OUT/report.md and
OUT/claims.md hold one claims table with a figure/verdict column pair per label, and link the
reports. Labels (--label, once per dir in order) default to the folders' names; they name
folders, so they are checked first, and nothing is written before every dir has runs.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from . import claims as claims_mod
from .build import _no_absolute_paths, _rel, build_report, format_result
from .data import discover

LABEL_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def build_reports(runs_dirs: list[str | Path], out: str | Path,
                  labels: list[str] | None = None, bootstrap_reps: int = 2000, seed: int = 0,
                  reduced: str | None = None, command: str | None = None) -> dict[str, Any]:
    """Several runs dirs (e.g. one per preset): the full report of each, claims included,
    in out/<label>/, and out/report.md + out/claims.md with one claims table holding a
    figure/verdict column pair per label. Labels default to the folders' names."""
    dirs = [Path(d) for d in runs_dirs]
    labels = list(labels) if labels else [d.resolve().name for d in dirs]
    if len(labels) != len(dirs):
        raise ValueError(f"--label given {len(labels)} time(s) for {len(dirs)} runs dirs: "
                         "give one label per runs dir, in the same order")
    bad = [lab for lab in labels if not LABEL_RE.fullmatch(lab)]
    if bad:
        raise ValueError(f"label {bad[0]!r} is invalid: letters, digits, '.', '_', '-' only "
                         "(it names a folder of the report)")
    if len(set(labels)) != len(labels):
        raise ValueError(f"two runs dirs share the label {_first_dup(labels)!r}: name them "
                         "with --label NAME, once per runs dir")
    for d in dirs:  # fail before writing anything
        if not discover(d):
            raise ValueError(f"no runs under {d}: nothing to report (a run folder holds "
                             "config.yaml or metrics.csv)")
    out = Path(out)
    subs, columns = [], []
    for d, lab in zip(dirs, labels):
        sub_cmd = command
        if sub_cmd:  # every runs dir in it relative to this sub-report, not just its own
            for other in dirs:
                sub_cmd = _no_absolute_paths(sub_cmd, other, out / lab)
        subs.append(build_report(d, out / lab, reduced=reduced, bootstrap_reps=bootstrap_reps,
                                 seed=seed, title=f"svmix reproduction report: {lab}",
                                 command=sub_cmd, claims=True, claims_label=lab))
        columns += claims_mod.columns_for(discover(d), lab, reps=bootstrap_reps, seed=seed)
    notes = [f"{lab}: {r['reduced']}" for lab, r in zip(labels, subs) if r["reduced"]]
    table = claims_mod.claims_markdown(columns, note="; ".join(notes) or None)
    md = ["# The paper's claims against our runs", "",
          "One figure/verdict column pair per runs dir: "
          + ", ".join(f"`{lab}` (runs under `{_rel(d, out)}`)" for d, lab in zip(dirs, labels))
          + (f"; built by `{command}`" if command else "") + ".", ""] + table[2:]
    links = ["## Reports", ""] + [
        f"- `{lab}`: [{lab}/report.md]({lab}/report.md), {r['runs']} runs"
        + (f", {len(r['incomplete'])} incomplete or missing" if r["incomplete"] else "")
        + (f" — *{r['reduced']}*" if r["reduced"] else "") for lab, r in zip(labels, subs)]
    claims_text, text = "\n".join(md) + "\n", "\n".join(md + links) + "\n"
    for d in dirs:
        claims_text = _no_absolute_paths(claims_text, d, out)
        text = _no_absolute_paths(text, d, out)
    (out / "report.md").write_text(text)
    (out / "claims.md").write_text(claims_text)
    return {"out": str(out), "report": str(out / "report.md"),
            "claims_md": str(out / "claims.md"), "labels": labels, "reports": subs,
            "claims": claims_mod.claims_json(columns)}


def _first_dup(xs: list[str]) -> str:
    return next(x for i, x in enumerate(xs) if x in xs[:i])


def format_multi(res: dict[str, Any]) -> str:
    lines = [f"claims: {res['claims_md']} ({', '.join(res['labels'])})",
             f"  index: {res['report']}"]
    for lab, sub in zip(res["labels"], res["reports"]):
        lines.append(f"  [{lab}] " + format_result(sub).replace("\n", f"\n  [{lab}] "))
    return "\n".join(lines)
