#!/usr/bin/env python3
"""Checks the module graph: the silo:: links each module's CMakeLists.txt declares must equal the
table in docs/architecture.md, and no source may include a module's header that its links do not
reach (an upward or sideways include fails even if transitive links would hide it)."""
import pathlib
import re
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".").resolve()
modules = ["core", "acquisition", "simulation", "analysis", "calibration", "dem_fit", "live"]

declared = {}
for m in modules:
    text = (root / m / "CMakeLists.txt").read_text()
    call = re.search(r"silo_add_module\((.*?)\)\s*$", text, re.S | re.M)
    deps = set(re.findall(r"silo::(\w+)", call.group(1))) - {"build_flags"}
    declared[m] = deps
app = (root / "app" / "CMakeLists.txt").read_text()
declared["app"] = set(re.findall(r"silo::(\w+)", app)) - {"build_flags"}

doc = (root / "docs" / "architecture.md").read_text()
documented = {}
for line in doc.splitlines():
    row = re.match(r"\|\s*`silo::(\w+)`\s*\|\s*([^|]*)\|", line) or re.match(r"\|\s*`silo` \(app\)\s*\|\s*([^|]*)\|", line)
    if not row:
        continue
    if line.lstrip("| ").startswith("`silo` (app)"):
        documented["app"] = set(re.findall(r"silo::(\w+)", row.group(1)))
    else:
        documented[row.group(1)] = set(re.findall(r"silo::(\w+)", row.group(2)))

errors = []
for m, deps in declared.items():
    if m not in documented:
        errors.append(f"docs/architecture.md has no row for {m}")
    elif documented[m] != deps:
        errors.append(f"{m}: CMake links {sorted(deps)}, docs/architecture.md says {sorted(documented[m])}")

def reach(m, seen=None):
    seen = set() if seen is None else seen
    for d in declared.get(m, ()):
        if d not in seen:
            seen.add(d)
            reach(d, seen)
    return seen

for m in modules + ["app"]:
    allowed = reach(m) | {m}
    for src in (root / m).rglob("*"):
        if src.suffix not in (".hpp", ".cpp", ".h", ".ino"):
            continue
        for inc in re.findall(r'#include\s+"silo/(\w+)/', src.read_text(errors="replace")):
            if inc not in allowed:
                errors.append(f"{src.relative_to(root)} includes silo/{inc}/ but {m} does not link silo::{inc}")

if "acquisition" in reach("simulation") or "simulation" in reach("acquisition"):
    errors.append("acquisition and simulation must never depend on each other")
for m in ("acquisition", "simulation"):
    if "analysis" in reach(m) or "calibration" in reach(m):
        errors.append(f"{m} must depend on core only")

for e in errors:
    print("layering:", e)
print(f"layering: {'FAILED' if errors else 'ok'} ({len(declared)} targets checked)")
sys.exit(1 if errors else 0)
