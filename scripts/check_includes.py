#!/usr/bin/env python3
"""The library split, checked: the CLI (tools/pixood/) includes only public headers (pixood/...), its own headers
and pixood_tools' headers; the core library never includes pixood_tools. Exit 1 listing every violation."""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORE = {"core", "io", "model", "stages", "backend", "api"}
TOOLS = {"bench", "data", "eval", "export", "fit", "robotlog", "run", "synth", "video"}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def includes(path):
    return INCLUDE.findall(path.read_text(encoding="utf-8"))


def main():
    bad = []
    cli = ROOT / "tools" / "pixood"
    local = {p.name for p in cli.iterdir() if p.suffix == ".h"}
    for f in sorted(cli.glob("*.[ch]pp")) + sorted(cli.glob("*.h")):
        for inc in includes(f):
            top = inc.split("/")[0]
            if inc in local or top == "pixood" or top in TOOLS:
                continue
            bad.append(f"{f.relative_to(ROOT)}: includes \"{inc}\" (the CLI may include public and pixood_tools headers only)")
    for folder in sorted(CORE):
        for f in sorted((ROOT / "src" / folder).rglob("*")):
            if f.suffix not in (".h", ".cpp", ".cu", ".cuh"):
                continue
            for inc in includes(f):
                if inc.split("/")[0] in TOOLS:
                    bad.append(f"{f.relative_to(ROOT)}: includes \"{inc}\" (the pixood library must not depend on pixood_tools)")
    for line in bad:
        print(line)
    print(f"{len(bad)} include rule violation(s)" if bad else "include rules hold")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
