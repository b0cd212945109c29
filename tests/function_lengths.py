#!/usr/bin/env python3
"""Lists the longest functions of the C++ tree (a text heuristic: a definition is a line ending
in '{' whose signature looks like one, measured to its closing brace) and fails when one is
longer than the limit. Usage: function_lengths.py ROOT [--limit N] [--top N]"""
import argparse
import os
import re
import sys

SIGNATURE = re.compile(r"^([\w:<>,\*&~\[\]]+\s+)+[\*&]?~?[A-Za-z_][\w:]*\s*\(.*\)\s*(const)?\s*(override)?\s*(noexcept)?"
                       r"\s*(->\s*[\w:<>]+\s*)?(:\s*.*)?\{$")
NOT_A_FUNCTION = ("if", "for", "while", "switch", "else", "do", "namespace", "struct", "class", "enum", "try", "}",
                  "return", "catch")


def definitions(lines):
    i = 0
    while i < len(lines):
        line = lines[i]
        start = None
        if line.rstrip().endswith("{") and not line.strip().startswith(NOT_A_FUNCTION):
            k, text = i, line
            while k > 0 and text.count("(") > text.count(")"):
                k -= 1
                text = lines[k] + " " + text
            while k > 0 and k > i - 6 and not re.match(r"^\s*$|.*[;{}]\s*$|^\s*//|^\s*#", lines[k - 1]):
                k -= 1
                text = lines[k] + " " + text
            flat = " ".join(text.split())
            if SIGNATURE.match(flat) and "=" not in flat.split("(")[0] and not flat.startswith(("return", "else", "case")):
                start = (k, re.search(r"([~\w:]+)\s*\(", flat).group(1))
        if start is None:
            i += 1
            continue
        depth, end = 0, i
        for e in range(i, len(lines)):
            depth += lines[e].count("{") - lines[e].count("}")
            if depth <= 0:
                end = e
                break
        yield end - start[0] + 1, start[1]
        i = end + 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("--limit", type=int, default=100)
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args()
    rows = []
    for sub in ("core", "client", "server", "bench", "tests"):
        for dirpath, _, files in os.walk(os.path.join(a.root, sub)):
            for name in files:
                if name.endswith((".cpp", ".h")):
                    path = os.path.join(dirpath, name)
                    lines = open(path, errors="replace").read().split("\n")
                    rows += [(n, fn, os.path.relpath(path, a.root)) for n, fn in definitions(lines)]
    rows.sort(reverse=True)
    over = [r for r in rows if r[0] > a.limit]
    for n, fn, path in rows[: a.top]:
        print(f"{n:5d}  {fn}  ({path})")
    print(f"{len(rows)} functions, {len(over)} over {a.limit} lines, {len([r for r in rows if r[0] > 60])} over 60")
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
