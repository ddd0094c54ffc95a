"""`sngnn table`: the markdown table of a search's results, read from its study."""

from __future__ import annotations

import argparse
import sys

from .common import search_modules

HELP = "markdown table of a search's results (from its study)"


def add_arguments(tb: argparse.ArgumentParser) -> None:
    from ..offline.search.defaults import DEFAULT_STORAGE, DEFAULT_STUDY

    tb.add_argument("--storage", default=DEFAULT_STORAGE, help="Optuna storage URL")
    tb.add_argument("--study", default=DEFAULT_STUDY, help="search name")
    tb.add_argument("--results", metavar="FILE.jsonl",
                    help="an old JSON-lines results file: imported into the study first")
    tb.add_argument("--pruners", action="store_true",
                    help="instead: replay every pruner on the study's unpruned trials")
    tb.add_argument("--out", help="markdown file to put the table in (between its markers)")


def run(args: argparse.Namespace) -> int:
    from ..offline.search.defaults import hide_password

    if (modules := search_modules("table", "table")) is None:
        return 2
    (table,) = modules

    try:
        if args.results:  # the old JSON-lines record: imported once (again: adds nothing)
            table.import_jsonl(args.results, args.storage, args.study)
        rows = table.read_study(args.storage, args.study)
        if not rows:
            raise ValueError(f"no finished trials in study {args.study!r} of "
                             f"{hide_password(args.storage)}")
        if args.pruners:
            text = table.render_pruners(rows)
            if args.out:
                table.write_between(args.out, text, table.PRUNE_BEGIN, table.PRUNE_END)
        else:
            text = table.render_table(rows)
            if args.out:
                table.write_between(args.out, text)
    except (OSError, ValueError) as exc:
        print(f"sngnn table: {exc}", file=sys.stderr)
        return 2
    print(text, end="")
    return 0
