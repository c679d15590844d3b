#!/usr/bin/env python3
"""Checks the size rules for the flight code in src/ and hal/:

  - a source file has at most 600 lines, unless its first comment says why it is longer
    (a line containing "longer than 600 lines because"); none has more than 800;
  - a function has at most 120 lines, unless the comment just above it says why
    ("longer than 120 lines because").

    scripts/check-sizes.py

Functions are found with Universal Ctags (their start and end lines). A file that does one job
rarely needs more; the split goes along the jobs, not by line count.
"""
import os
import subprocess
import sys

MAX_FILE = 600
HARD_MAX_FILE = 800
MAX_FUNCTION = 120
FILE_REASON = "longer than 600 lines because"
FUNCTION_REASON = "longer than 120 lines because"


def tracked_sources(root):
    out = subprocess.run(["git", "ls-files", "src", "hal"], cwd=root, check=True, capture_output=True, text=True)
    return [f for f in out.stdout.split() if f.endswith((".cpp", ".h", ".inc", ".c"))]


def functions(root, files):
    """(file, name, first line, last line) of every function definition."""
    cmd = ["ctags", "--output-format=u-ctags", "--fields=+ne", "--kinds-C++=f", "--language-force=C++", "-f", "-"]
    out = subprocess.run(cmd + files, cwd=root, check=True, capture_output=True, text=True)
    for line in out.stdout.splitlines():
        if line.startswith("!_"):
            continue
        parts = line.split("\t")
        fields = dict(p.split(":", 1) for p in parts[3:] if ":" in p)
        if "line" in fields and "end" in fields:
            yield parts[1], parts[0], int(fields["line"]), int(fields["end"])


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    files = tracked_sources(root)
    errors = []
    texts = {}
    for f in files:
        with open(os.path.join(root, f), encoding="utf-8", errors="replace") as fh:
            texts[f] = fh.read().splitlines()
        n = len(texts[f])
        head = "\n".join(texts[f][:20])
        if n > HARD_MAX_FILE:
            errors.append(f"{f}: {n} lines, over {HARD_MAX_FILE}")
        elif n > MAX_FILE and FILE_REASON not in head:
            errors.append(f"{f}: {n} lines, over {MAX_FILE} (split it along its jobs, or say why at the top)")
    for f, name, first, last in functions(root, files):
        length = last - first + 1
        if length <= MAX_FUNCTION:
            continue
        above = "\n".join(texts[f][max(0, first - 6):first - 1])
        if FUNCTION_REASON not in above:
            errors.append(f"{f}:{first}: {name}() has {length} lines, over {MAX_FUNCTION}")
    for e in errors:
        print(f"check-sizes: {e}", file=sys.stderr)
    if errors:
        return 1
    print(f"check-sizes: {len(files)} files in src/ and hal/, none over {MAX_FILE} lines, no function over "
          f"{MAX_FUNCTION}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
