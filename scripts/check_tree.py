#!/usr/bin/env python3
"""Checks that the module tree of docs/ARCHITECTURE.md matches crates/.

Per crate (a line `crates/NAME/src/` of the tree's text block starts its
section), every source file below `src/` must be named in the section (by
its file name; `mod.rs` excepted), every folder as `name/`, and every
`name.rs` and `name/` the section names must exist there. Prints each
mismatch and exits 1 if there is any.

    python3 scripts/check_tree.py
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "ARCHITECTURE.md"


def sections(text: str) -> dict[str, str]:
    """The tree's text per crate name."""
    m = re.search(r"## Module tree\s*```text\n(.*?)```", text, re.S)
    if m is None:
        raise SystemExit(f"{DOC}: no ```text block under '## Module tree'")
    out: dict[str, str] = {}
    name = None
    for line in m.group(1).splitlines():
        head = re.match(r"crates/([\w-]+)/src/\s*$", line)
        if head:
            name = head.group(1)
            out[name] = ""
        elif name is not None:
            out[name] += line + "\n"
    return out


def main() -> int:
    problems: list[str] = []
    tree = sections(DOC.read_text())
    for crate in sorted(p.name for p in (ROOT / "crates").iterdir() if (p / "src").is_dir()):
        src = ROOT / "crates" / crate / "src"
        if crate not in tree:
            problems.append(f"{DOC.name}: crate {crate} is missing from the module tree")
            continue
        text = tree[crate]
        named_files = set(re.findall(r"\b(\w+\.rs)\b", text))
        named_dirs = set(re.findall(r"\b(\w+)/", text))
        files = {p.name for p in src.rglob("*.rs")}
        dirs = {p.name for p in src.rglob("*") if p.is_dir()}
        for f in sorted(files - named_files - {"mod.rs"}):
            problems.append(f"{DOC.name}: {crate}: file {f} is not in the module tree")
        for d in sorted(dirs - named_dirs):
            problems.append(f"{DOC.name}: {crate}: folder {d}/ is not in the module tree")
        for f in sorted(named_files - files):
            problems.append(f"{DOC.name}: {crate}: the tree names {f}, which does not exist")
        for d in sorted(named_dirs - dirs):
            problems.append(f"{DOC.name}: {crate}: the tree names {d}/, which does not exist")
    for p in problems:
        print(p)
    if not problems:
        print("the module tree matches the source files")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
