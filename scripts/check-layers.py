#!/usr/bin/env python3
"""Checks flyvo's layering from the sources and the build graph.

    scripts/check-layers.py BUILD_DIR

BUILD_DIR is a configured build tree (its layers.txt is written by cmake/FlyvoModules.cmake).
The rules, each of which fails the check:
  1. Every folder of public headers, include/flyvo/<module>/, is owned by exactly one target.
  2. A target's sources, and the local headers they include, include a public header
     ("flyvo/<module>/x.h") only of its own module or of a module it can see: one it links,
     or one that a linked target links PUBLIC, transitively.
  3. A module's public headers include only their own module and modules that the owning
     target links PUBLIC (transitively), so whoever links the target can compile them.
  4. No public header includes OpenCV: its types stay behind the modules' own interfaces.
  5. A public header does not include a target's private headers ("x.h" beside the sources).
The compiler already rejects most violations of rule 2, because each target's include path
holds only the subtrees it can see; this script also covers rule 3 and names the offending
line, which the compiler cannot.
"""
import os
import re
import sys
from collections import defaultdict

INCLUDE_RE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def parse_layers(path):
    targets = {}
    current = None
    with open(path, encoding="utf-8") as f:
        for line in f:
            key, _, value = line.rstrip("\n").partition(" ")
            if key == "target":
                current = {"module": None, "dir": None, "sources": [], "public": [], "all": []}
                targets[value] = current
            elif key == "module":
                current["module"] = value
            elif key == "dir":
                current["dir"] = value
            elif key == "source":
                current["sources"].append(value)
            elif key == "public":
                current["public"].append(value)
            elif key == "private":
                current["all"].append(value)
    return targets


def public_closure(targets, name, seen=None):
    """The target and every target it passes on to its users (PUBLIC links, transitively)."""
    if seen is None:
        seen = set()
    if name in seen or name not in targets:
        return seen
    seen.add(name)
    for dep in targets[name]["public"]:
        public_closure(targets, dep, seen)
    return seen


def modules_of(targets, names):
    return {targets[n]["module"] for n in names if targets[n]["module"]}


def includes(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, 1):
            m = INCLUDE_RE.match(line)
            if m:
                yield number, m.group(1), m.group(2)


def module_of_header(include):
    # "flyvo/hal/v4l2/v4l2_camera.h" -> "hal/v4l2"
    return os.path.dirname(include[len("flyvo/"):])


def main():
    if len(sys.argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    build = sys.argv[1]
    layers_file = os.path.join(build, "layers.txt")
    if not os.path.isfile(layers_file):
        print(f"check-layers: {layers_file}: not found (configure the build first)", file=sys.stderr)
        return 2
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    include_root = os.path.join(root, "include", "flyvo")
    targets = parse_layers(layers_file)
    errors = []

    def rel(path):
        return os.path.relpath(path, root)

    def foreign(inc, allowed, how):
        """Why including `inc` breaks the layering, or None if it is allowed."""
        module = module_of_header(inc)
        if module in allowed:
            return None
        owner = ", ".join(owners.get(module, ["no target"]))
        return f'"{inc}" of {owner}, which it does not {how}'

    # Rule 1.
    owners = defaultdict(list)
    for name, t in targets.items():
        if t["module"]:
            owners[t["module"]].append(name)
    for module, names in owners.items():
        if len(names) > 1:
            errors.append(f"include/flyvo/{module}/ is owned by several targets: {', '.join(sorted(names))}")
    for dirpath, _, files in os.walk(include_root):
        if any(f.endswith(".h") for f in files):
            module = os.path.relpath(dirpath, include_root)
            if module not in owners:
                errors.append(f"include/flyvo/{module}/ is owned by no target (flyvo_module_headers)")

    # Rule 2: every target's sources and the local headers they reach.
    for name, t in sorted(targets.items()):
        visible = set()
        for dep in set(t["all"]) | set(t["public"]) | {name}:
            visible |= public_closure(targets, dep)
        allowed = modules_of(targets, visible)
        pending = [s for s in t["sources"] if s.startswith(root + os.sep) and os.path.isfile(s)]
        done = set()
        while pending:
            path = pending.pop()
            if path in done:
                continue
            done.add(path)
            for number, kind, inc in includes(path):
                if kind == '"' and inc.startswith("flyvo/"):
                    problem = foreign(inc, allowed, "link")
                    if problem:
                        errors.append(f"{rel(path)}:{number}: target {name} includes {problem}")
                elif kind == '"':
                    local = os.path.normpath(os.path.join(os.path.dirname(path), inc))
                    if os.path.isfile(local) and local.startswith(root + os.sep):
                        pending.append(local)

    # Rules 3-5: the public headers of each module.
    for name, t in sorted(targets.items()):
        if not t["module"]:
            continue
        visible = set()
        for dep in set(t["public"]) | {name}:
            visible |= public_closure(targets, dep)
        allowed = modules_of(targets, visible)
        folder = os.path.join(include_root, t["module"])
        for header in sorted(os.listdir(folder)):
            path = os.path.join(folder, header)
            if not header.endswith(".h") or not os.path.isfile(path):
                continue
            for number, kind, inc in includes(path):
                where = f"{rel(path)}:{number}"
                if inc.startswith("opencv2/") or inc.startswith("opencv4/"):
                    errors.append(f"{where}: public header includes OpenCV (<{inc}>)")
                elif kind == '"' and inc.startswith("flyvo/"):
                    problem = foreign(inc, allowed, "link PUBLIC")
                    if problem:
                        errors.append(f"{where}: public header of {name} includes {problem}")
                elif kind == '"':
                    errors.append(f"{where}: public header includes the private header \"{inc}\"")

    for e in errors:
        print(f"check-layers: {e}", file=sys.stderr)
    checked = sum(1 for t in targets.values() if t["module"])
    if errors:
        print(f"check-layers: {len(errors)} violation(s) over {len(targets)} targets", file=sys.stderr)
        return 1
    print(f"check-layers: {len(targets)} targets, {checked} modules: every include within the layering")
    return 0


if __name__ == "__main__":
    sys.exit(main())
