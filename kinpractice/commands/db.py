"""``kinpractice db``: inspect, export and import knowledge databases."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from kinpractice.commands._output import FILE_RULE, DIRECTORY_RULE, output_file, output_directory


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "db",
        help="inspect, export and import knowledge databases of example movements",
        description="Inspect, export (npz + JSON) and import knowledge databases of example movements.",
    )
    actions = parser.add_subparsers(dest="db_command", metavar="ACTION")
    parser.set_defaults(func=lambda args: _missing_action(parser))

    info = actions.add_parser("info", help="summary: movements per task and source, query ranges, rewards, state")
    info.add_argument("file", type=Path, help="knowledge database (SQLite), opened read-only")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=_info)

    export = actions.add_parser("export", help="write every movement to DIR as movements.json + one npz each")
    export.add_argument("file", type=Path, help="knowledge database (SQLite), opened read-only")
    export.add_argument("directory", type=Path, help=f"new or empty directory ({DIRECTORY_RULE}); a non-empty one is "
                        "refused")
    export.set_defaults(func=_export)

    imp = actions.add_parser("import", help="read an export directory into a knowledge database")
    imp.add_argument("directory", type=Path, help="directory written by 'kinpractice db export'")
    imp.add_argument("file", type=Path, help=f"knowledge database, created if missing ({FILE_RULE}); a failed "
                     "import stores nothing and creates no file")
    imp.add_argument(
        "--new-ids",
        action="store_true",
        help="give the movements new ids (to merge into a database that has its own); the state is not imported",
    )
    imp.set_defaults(func=_import)


def _missing_action(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _format_summary(summary: dict) -> str:
    created = summary["created"]
    lines = [
        f"{summary['path']}: kinpractice knowledge database, schema version {summary['schema_version']}",
        f"  created {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(created)) if created else 'unknown'}"
        f" by {summary['created_by'] or 'unknown'}",
        f"  {summary['movements']} movements",
    ]
    for task, t in summary["tasks"].items():
        sources = ", ".join(f"{n} {s}" for s, n in t["by_source"].items())
        lines.append(f"  task {task}: {t['movements']} movements ({sources})")
        ranges = ", ".join(f"[{lo:.6g}, {hi:.6g}]" for lo, hi in zip(t["query_min"], t["query_max"]))
        lines.append(f"    query ({t['query_dim']} dims) ranges: {ranges}")
        lines.append(f"    parameters per movement: {', '.join(str(n) for n in t['n_parameters'])}")
        r = t["rewards"]
        if r["count"]:
            lines.append(
                f"    reward: {r['count']} rated, mean {r['mean']:.4g}, min {r['min']:.4g}, max {r['max']:.4g}"
            )
        else:
            lines.append("    reward: none rated")
    keys = summary["state_keys"]
    lines.append(f"  state keys: {', '.join(keys) if keys else 'none'}")
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    from kinpractice.knowledge import KnowledgeBase

    with KnowledgeBase(args.file, readonly=True) as kb:
        summary = kb.summary()
    print(json.dumps(summary, indent=1) if args.json else _format_summary(summary))
    return 0


def _export(args: argparse.Namespace) -> int:
    from kinpractice.knowledge import KnowledgeBase, export_database

    output_directory(args.directory, "DIR", empty=True)
    with KnowledgeBase(args.file, readonly=True) as kb:
        n = len(kb)
        index = export_database(kb, args.directory)
    print(f"exported {n} movements from {args.file} to {index.parent}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from kinpractice.knowledge import import_database

    output_file(args.file, "FILE")
    ids = import_database(args.directory, args.file, keep_ids=not args.new_ids)
    print(f"imported {len(ids)} movements from {args.directory} into {args.file}")
    return 0
