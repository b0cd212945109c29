#!/usr/bin/env python3
"""Checks every include between core modules against the table of allowed dependencies in
docs/architecture.md (the modules a module may use, and theirs). Module tests may also use
core/synth for their captures, except in render, bsdf, stage1 and stage2, which know nothing of
it. Prints each include the table does not allow; exits 1 when there is one."""
import os
import re
import sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
doc = open(os.path.join(root, "docs", "architecture.md")).read()
section = doc.split("## Modules and their allowed dependencies", 1)[1].split("\n## ", 1)[0]
direct = {}
for line in section.splitlines():
    m = re.match(r"\|\s*`core/(\w+)`\s*\|([^|]*)\|", line)
    if m:
        direct[m.group(1)] = {d.strip() for d in m.group(2).split(",") if d.strip()}

def closure(module, seen=None):
    seen = set() if seen is None else seen
    for d in direct.get(module, ()):
        if d not in seen:
            seen.add(d)
            closure(d, seen)
    return seen

NO_SYNTH = {"render", "bsdf", "stage1", "stage2"}
problems = []
modules = sorted(d for d in os.listdir(os.path.join(root, "core")) if os.path.isdir(os.path.join(root, "core", d)))
for module in modules:
    if module not in direct:
        problems.append(f"core/{module}: not in the table of docs/architecture.md")
        continue
    allowed = closure(module) | {module}
    for dirpath, _, files in os.walk(os.path.join(root, "core", module)):
        for name in files:
            if not name.endswith((".cpp", ".h")):
                continue
            path = os.path.join(dirpath, name)
            is_test = "_test" in name
            for n, line in enumerate(open(path, errors="replace"), 1):
                inc = re.match(r'\s*#\s*include\s+"core/(\w+)/', line)
                if not inc or inc.group(1) in allowed:
                    continue
                used = inc.group(1)
                if is_test and used == "synth" and module not in NO_SYNTH:
                    continue
                problems.append(f"{os.path.relpath(path, root)}:{n}: core/{module} may not include core/{used}")
for p in problems:
    print(p)
print(f"{len(modules)} modules checked, {len(problems)} disallowed includes")
sys.exit(1 if problems else 0)
