#!/usr/bin/env python3
"""Lists import cycles between the source files of each crate in crates/.

A file imports another when one of its `use` paths (`crate::`, `super::`,
`self::`) resolves to that file, or when its code names a path through
`crate::` inline (`crate::spatial::hat(..)`); `mod x;` declarations, doc
comments and comments are not imports. Prints every strongly
connected group of more than one file and exits 1 if there is any.

    python3 scripts/check_cycles.py            # all crates
    python3 scripts/check_cycles.py velcontact-core
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
USE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", re.M)
INLINE = re.compile(r"\bcrate(?:::[a-z_][a-z0-9_]*)+")


def module_of(src: Path, f: Path) -> list[str]:
    """The module path of file `f` under the crate's `src`."""
    parts = list(f.relative_to(src).with_suffix("").parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return parts


def file_of(src: Path, path: list[str]) -> Path | None:
    """The file that holds the longest prefix of module path `path`."""
    for n in range(len(path), 0, -1):
        p = src.joinpath(*path[:n])
        for cand in (p.with_suffix(".rs"), p / "mod.rs"):
            if cand.is_file():
                return cand
    return None


def expand(tree: str) -> list[str]:
    """`a::{b, c::{d, e}}` into `a::b`, `a::c::d`, `a::c::e`."""
    tree = re.sub(r"\s+", "", tree)
    m = re.match(r"^(.*?)\{(.*)\}$", tree)
    if not m:
        return [tree]
    head, body = m.groups()
    items, depth, cur = [], 0, ""
    for ch in body:
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    if cur:
        items.append(cur)
    return [head + x for item in items for x in expand(item)]


def edges(src: Path) -> dict[Path, set[Path]]:
    out: dict[Path, set[Path]] = {}
    for f in sorted(src.rglob("*.rs")):
        mod = module_of(src, f)
        deps: set[Path] = set()
        text = re.sub(r"#\[cfg\(test\)\]\s*mod tests\s*\{.*", "", f.read_text(), flags=re.S)
        code = "\n".join(line.split("//")[0] for line in text.splitlines())
        paths = [p for m in USE.finditer(code) for p in expand(m.group(1))]
        paths += INLINE.findall(USE.sub("", code))
        for path in paths:
            parts = path.split("::")
            if parts[0] == "crate":
                base, rest = [], parts[1:]
            elif parts[0] == "super":
                base, rest = mod[:-1], parts[1:]
                while rest and rest[0] == "super":
                    base, rest = base[:-1], rest[1:]
            elif parts[0] == "self":
                base, rest = mod, parts[1:]
            else:
                continue
            target = file_of(src, base + rest) if rest else None
            if target is not None and target != f:
                deps.add(target)
        out[f] = deps
    return out


def cycles(graph: dict[Path, set[Path]]) -> list[list[Path]]:
    """Strongly connected components of more than one node (Tarjan)."""
    index: dict[Path, int] = {}
    low: dict[Path, int] = {}
    stack: list[Path] = []
    on: set[Path] = set()
    found: list[list[Path]] = []
    counter = [0]

    def visit(v: Path) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    return found


def main() -> int:
    names = sys.argv[1:] or sorted(p.name for p in (ROOT / "crates").iterdir() if (p / "src").is_dir())
    bad = 0
    for name in names:
        src = ROOT / "crates" / name / "src"
        for comp in cycles(edges(src)):
            bad += 1
            print(f"{name}: " + " <-> ".join(str(p.relative_to(src)) for p in comp))
    if bad == 0:
        print("no import cycles between files")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
