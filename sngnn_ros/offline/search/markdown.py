"""Generated blocks of the markdown docs: a block lives between two HTML-comment markers."""

from __future__ import annotations

import re
from pathlib import Path

MARK_BEGIN, MARK_END = "<!-- sngnn table: begin -->", "<!-- sngnn table: end -->"


def write_between(out: str | Path, text: str, begin: str = MARK_BEGIN,
                  end: str = MARK_END) -> None:
    """Put `text` between the markers of file `out` (a new file: just the block)."""
    out = Path(out)
    block = f"{begin}\n{text}{end}"
    old = out.read_text() if out.is_file() else ""
    if begin in old and end in old:
        pattern = re.escape(begin) + ".*?" + re.escape(end)
        new = re.sub(pattern, lambda _: block, old, count=1, flags=re.S)
    else:
        new = (old.rstrip() + "\n\n" if old else "# Architecture comparison\n\n") + block + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(new)
