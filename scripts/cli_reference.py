#!/usr/bin/env python3
"""Regenerates the "Every option" section of docs/cli.md from the --help of a built silo binary.

Usage: scripts/cli_reference.py [--check] build/ci/app/silo [docs/cli.md]
With --check nothing is written: exit 1, naming the first differing line, when docs/cli.md is not
what the binary's --help gives (the ctest docs.cli_reference).
Every command and subcommand gets its --help verbatim (the -h,--help line left out), in the
order `silo --help` lists them, so the reference cannot drift from the binary.
"""
import re
import subprocess
import sys

HEADING = "## Every option (the `--help` of each subcommand)"


def help_text(silo, words):
    out = subprocess.run([silo, *words, "--help"], capture_output=True, text=True, check=True).stdout
    return out


def subcommands(text):
    names, inside = [], False
    for line in text.splitlines():
        if line.startswith("Subcommands:"):
            inside = True
            continue
        if inside:
            m = re.match(r"^  (\S+)\s", line)
            if m:
                names.append(m.group(1))
            elif line and not line.startswith("   "):
                inside = False
    return names


def sections(silo, words):
    text = help_text(silo, words)
    if words:
        body = "\n".join(l for l in text.rstrip().splitlines() if not l.startswith("  -h,--help"))
        yield f"### silo {' '.join(words)}\n\n```\n{body}\n```\n"
    for name in subcommands(text):
        yield from sections(silo, [*words, name])


def main():
    args = sys.argv[1:]
    check = "--check" in args
    args = [a for a in args if a != "--check"]
    if not args:
        sys.exit(__doc__.strip())
    silo = args[0]
    doc = args[1] if len(args) > 1 else "docs/cli.md"
    try:
        text = open(doc, encoding="utf-8").read()
    except OSError as e:
        sys.exit(f"{doc}: cannot read: {e.strerror}")
    head, sep, tail = text.partition(HEADING)
    if not sep:
        sys.exit(f"{doc}: no line '{HEADING}'")
    intro = tail.split("\n### ", 1)[0]
    new = head + HEADING + intro.rstrip() + "\n\n" + "\n".join(sections(silo, []))
    if check:
        if new == text:
            return
        old_lines, new_lines = text.splitlines(), new.splitlines()
        n = next((i for i, (a, b) in enumerate(zip(old_lines, new_lines)) if a != b),
                 min(len(old_lines), len(new_lines)))
        want = new_lines[n] if n < len(new_lines) else "(end of file)"
        sys.exit(f"{doc}:{n + 1}: differs from the --help of {silo}: expected '{want}'; "
                 f"regenerate with scripts/cli_reference.py {silo} {doc}")
    with open(doc, "w", encoding="utf-8") as f:
        f.write(new)


if __name__ == "__main__":
    main()
