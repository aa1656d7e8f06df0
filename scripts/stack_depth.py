"""Worst-case stack depth from gcc -fcallgraph-info=su output (*.ci, VCG format).
usage: stack_depth.py DIR ENTRY... ; prints the deepest path below each entry function.
No recursion is assumed (the core has none; a cycle is reported as an error)."""
import re
import sys
from pathlib import Path

nodes, edges = {}, {}
for ci in Path(sys.argv[1]).glob("*.ci"):
    txt = ci.read_text()
    for m in re.finditer(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"', txt):
        title, label = m.group(1), m.group(2)
        su = re.search(r"(\d+) bytes? \((static|dynamic|bounded)", label)
        name = title.split(":")[-1]
        if su or name not in nodes:
            nodes[name] = int(su.group(1)) if su else 0
    for m in re.finditer(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"', txt):
        edges.setdefault(m.group(1).split(":")[-1], set()).add(m.group(2).split(":")[-1])


def depth(fn, seen=()):
    if fn in seen:
        raise SystemExit(f"recursion through {fn}")
    best, path = 0, []
    for callee in sorted(edges.get(fn, ())):
        d, p = depth(callee, seen + (fn,))
        if d > best:
            best, path = d, p
    return nodes.get(fn, 0) + best, [f"{fn}({nodes.get(fn, 0)})"] + path


for entry in sys.argv[2:]:
    d, p = depth(entry)
    print(f"  {entry}: {d} B via {' -> '.join(p)}")
