#!/usr/bin/env python3
"""One direction of dependence, checked on every quoted #include.

src/ folders form one order, lowest first (LAYERS): the pixood library's layers core → io → model (file data) →
backend (kernels, scorers included) → stages → api, then the pixood_tools folders in their own order (TOOLS).
A file in src/F/ may include headers of F itself and of folders before F, and public headers (pixood/...)
anywhere. The CLI (tools/pixood/) sits above everything but may include only public headers, pixood_tools
headers and its own. A src/ folder missing from the order is an error too
(place it before adding it). Exit 1 listing every violation.

Usage: check_includes.py [--root DIR]   (DIR: a source tree, default the one this script is in)
       check_includes.py --self-test      (small trees with one wrong include each must fail, a right one pass)
"""
import argparse
import pathlib
import re
import sys

LAYERS = ["core", "io", "model", "backend", "stages", "api"]
# The tools' order: each cross-folder edge points to an earlier folder (today synth → data, fit → data,
# bench → eval, inspect → bench, video → detect and synth, robotlog → detect; export uses only the library).
TOOLS = ["data", "synth", "eval", "fit", "bench", "inspect", "detect", "video", "robotlog", "export"]
ORDER = {name: rank for rank, name in enumerate(LAYERS + TOOLS)}
PUBLIC = "pixood"
SOURCES = (".h", ".cpp", ".cu", ".cuh")
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def includes(path):
    return INCLUDE.findall(path.read_text(encoding="utf-8"))


def check_src(root, bad):
    src = root / "src"
    for folder in sorted(p for p in src.iterdir() if p.is_dir()):
        here = folder.name
        if here not in ORDER:
            bad.append(f"src/{here}/: not in the layer order (add it to LAYERS or TOOLS in scripts/check_includes.py)")
            continue
        for f in sorted(folder.rglob("*")):
            if f.suffix not in SOURCES:
                continue
            for inc in includes(f):
                if "/" not in inc:
                    continue  # the file's own folder
                top = inc.split("/")[0]
                if top == PUBLIC or top == here:
                    continue
                if top not in ORDER:
                    bad.append(f"{f.relative_to(root)}: includes \"{inc}\" (unknown folder '{top}')")
                elif ORDER[top] > ORDER[here]:
                    bad.append(f"{f.relative_to(root)}: includes \"{inc}\" ({here} may not depend on {top}, "
                               f"which comes after it in {' → '.join(LAYERS + TOOLS)})")


def check_frontend(root, folder, bad):
    """The CLI: public headers, pixood_tools headers and its own files only."""
    if not folder.is_dir():
        return
    local = {p.name for p in folder.iterdir() if p.suffix == ".h"}
    for f in sorted(p for p in folder.iterdir() if p.suffix in SOURCES):
        for inc in includes(f):
            top = inc.split("/")[0]
            if inc in local or top == PUBLIC or top in TOOLS:
                continue
            bad.append(f"{f.relative_to(root)}: includes \"{inc}\" (only public (pixood/...) and pixood_tools "
                       f"headers here, not the library's internals)")


def violations(root):
    bad = []
    check_src(root, bad)
    check_frontend(root, root / "tools" / "pixood", bad)
    return bad


def self_test():
    """Each case: files of a tiny tree → whether the lint must refuse it."""
    import tempfile
    ok = {"src/core/a.h": "", "src/model/m.h": '#include "core/a.h"\n#include "pixood/x.h"\n',
          "src/stages/s.cpp": '#include "backend/b.h"\n#include "model/m.h"\n#include "s.h"\n',
          "src/export/e.cpp": '#include "fit/f.h"\n#include "api/p.h"\n',
          "tools/pixood/main.cpp": '#include "pixood/x.h"\n#include "eval/e.h"\n#include "cli.h"\n',
          "tools/pixood/cli.h": ""}
    cases = {
        "a layered tree": ({}, False),
        "model -> stages": ({"src/model/m.h": '#include "stages/s.h"\n'}, True),
        "core -> io": ({"src/core/a.h": '#include "io/i.h"\n'}, True),
        "backend -> api": ({"src/backend/b.cpp": '#include "api/p.h"\n'}, True),
        "api -> a tool": ({"src/api/p.cpp": '#include "detect/d.h"\n'}, True),
        "fit -> export (tools in order)": ({"src/fit/f.cpp": '#include "export/e.h"\n'}, True),
        "an unknown include folder": ({"src/io/i.cpp": '#include "misc/m.h"\n'}, True),
        "a folder outside the order": ({"src/misc/m.cpp": ""}, True),
        "the CLI -> a library internal": ({"tools/pixood/main.cpp": '#include "stages/frame.h"\n'}, True),
    }
    failed = 0
    for name, (extra, must_fail) in cases.items():
        with tempfile.TemporaryDirectory() as d:
            root = pathlib.Path(d)
            for rel, text in {**ok, **extra}.items():
                (root / rel).parent.mkdir(parents=True, exist_ok=True)
                (root / rel).write_text(text, encoding="utf-8")
            bad = violations(root)
        if bool(bad) != must_fail:
            failed += 1
            print(f"self-test '{name}': expected {'a violation' if must_fail else 'none'}, got {bad}")
    print(f"self-test: {len(cases) - failed}/{len(cases)} cases as expected")
    return 1 if failed else 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parent.parent)
    parser.add_argument("--self-test", action="store_true")
    args = parser.parse_args()
    if args.self_test:
        return self_test()
    bad = violations(args.root.resolve())
    for line in bad:
        print(line)
    print(f"{len(bad)} include rule violation(s)" if bad else "include rules hold")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
