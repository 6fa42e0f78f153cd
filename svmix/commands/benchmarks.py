"""`svmix benchmarks`: the registered benchmark versions and the variants a run may set."""

from __future__ import annotations

from .argtypes import DefaultsFormatter


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "benchmarks", formatter_class=DefaultsFormatter,
        help="the versioned benchmark IDs and their variants",
        description="Lists every registered benchmark version (the bare name is the latest) "
                    "and the variant fields `--set` accepts.")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import registry
    from .common import emit
    table = registry.version_table()
    res = {"versions": table, "variants": registry.VARIANT_FIELDS}
    width = max(len(r["id"]) for r in table)
    lines = ["benchmark versions (the bare name means the one marked latest):"]
    lines += [f"  {r['id']:<{width}}  {'latest' if r['latest'] else '      '}  {r['what']}"
              for r in table]
    lines.append("variants (--set FIELD=VALUE, recorded with the run):")
    lines += [f"  {k}: {v}" for k, v in registry.VARIANT_FIELDS.items()]
    emit(res, args.json, "\n".join(lines))
    return 0
