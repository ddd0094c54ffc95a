"""`sngnn table`: the markdown table of a search's results, read from its study."""

from __future__ import annotations

import argparse
import sys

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
    from ..offline.search.defaults import NEEDS_OPTUNA, hide_password

    try:
        from ..offline.search.table import (
            PRUNE_BEGIN,
            PRUNE_END,
            import_jsonl,
            read_study,
            render_pruners,
            render_table,
            write_between,
        )
    except ModuleNotFoundError as exc:
        if exc.name != "optuna":
            raise
        print(f"sngnn table: {NEEDS_OPTUNA}", file=sys.stderr)
        return 2

    try:
        if args.results:  # the old JSON-lines record: imported once (again: adds nothing)
            import_jsonl(args.results, args.storage, args.study)
        rows = read_study(args.storage, args.study)
        if not rows:
            raise ValueError(f"no finished trials in study {args.study!r} of "
                             f"{hide_password(args.storage)}")
        if args.pruners:
            text = render_pruners(rows)
            if args.out:
                write_between(args.out, text, PRUNE_BEGIN, PRUNE_END)
        else:
            text = render_table(rows)
            if args.out:
                write_between(args.out, text)
    except (OSError, ValueError) as exc:
        print(f"sngnn table: {exc}", file=sys.stderr)
        return 2
    print(text, end="")
    return 0
