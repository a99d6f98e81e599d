#!/usr/bin/env python3
"""Regenerates the "Every option" section of docs/cli.md from the --help of a built silo binary.

Usage: scripts/cli_reference.py build/ci/app/silo [docs/cli.md]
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
    silo = sys.argv[1]
    doc = sys.argv[2] if len(sys.argv) > 2 else "docs/cli.md"
    text = open(doc, encoding="utf-8").read()
    head, sep, tail = text.partition(HEADING)
    if not sep:
        sys.exit(f"{doc}: no line '{HEADING}'")
    intro = tail.split("\n### ", 1)[0]
    new = head + HEADING + intro.rstrip() + "\n\n" + "\n".join(sections(silo, [])) 
    with open(doc, "w", encoding="utf-8") as f:
        f.write(new)


if __name__ == "__main__":
    main()
