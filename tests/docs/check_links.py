#!/usr/bin/env python3
"""Every link and every cited repository file exists.

1. Every relative Markdown link in README.md and docs/**/*.md resolves: the file (or folder) and, when the link has
   one, the #anchor, compared with the headings of the target as GitHub turns them into anchors.
2. Every repository path cited in a doc or in a comment of a source, build or script file exists: a token that
   starts with one of the repository's top folders (`src/eval/`, `docs/eval.md`, `scripts/<name>.py`),
   or a header or source path as the code includes it (`core/check.h` under src/, `pixood/model.h` under
   include/), or a bare C++ file name whose stem is one of ours (`<name>.h` where only `<name>.cpp`
   exists). Templates (`cmd_<name>.cpp`, `{a,b}`, `*`, `DIR/NAME.npy`) and
   other projects' files (`dinov2/layers/block.py`: no top folder of ours) are not checked.
3. No file cites the external design notes the code was written from by name (SPEC_NAMES): what the code relies
   on is restated in docs/ and cited there.

Python standard library only. usage: check_links.py --source REPO [--verbose] | --self-test
Exits 1 with one line per broken reference (file:line: what), 0 otherwise. --self-test plants good and broken
references in a scratch tree and checks that exactly the broken ones are reported (so the check can fail).
"""

import argparse
import os
import re
import subprocess
import sys
import unicodedata

# Folders at the repository's top whose paths are checked when a token starts with them.
TOP = ("src", "include", "tools", "tests", "docs", "scripts", "cmake", "python", "benchmarks", ".ci")
TOP_FILES = ("README.md", "CMakeLists.txt", "pyproject.toml", "run")
# Where `core/check.h`-style include paths resolve, in order, after the citing file's own folder.
INCLUDE_ROOTS = ("", "src", "include", "tests", "python", "src/backend/cuda_emu/include")
# File kinds whose comments are read, by extension or name; `#` or `//` comments.
SLASH_COMMENT = (".h", ".hpp", ".cpp", ".cc", ".c", ".cu", ".cuh", ".in")
HASH_COMMENT = (".py", ".sh", ".cmake", ".toml", ".yml", ".yaml", ".txt", ".cfg")
HASH_NAMES = ("CMakeLists.txt", "run", ".gitignore")
# Extensions a cited bare file name may carry.
CITED_EXT = ("h", "hpp", "cpp", "cu", "cuh", "py", "md", "cmake", "sh", "toml", "tsv")

# Names of the external design notes that must not be cited: a citation of one points outside the repository.
SPEC_NAMES = ("pixood.md", "evaluation.md", "backbones.md", "performance.md")
SPEC_PATHS = ("../shared", "/work/shared", "shared/spec")

# Paths in other projects that look like ours.
EXTERNAL_PATHS = {"scripts/dinov2-to-gguf.py"}  # ggml's converter (benchmarks/scripts/peers)
# A path component that stands for any name: `benchmarks/scripts/peers/X.py`, `DIR/NAME.anomaly.npy`.
PLACEHOLDER_RE = re.compile(r"^(?:[A-Z]|[A-Z][A-Z0-9_]+)(?:\.[\w.]+)?$")
CXX_EXT = (".h", ".hpp", ".cpp", ".cu", ".cuh")

PATH_RE = re.compile(r"(?<![\w./$<{-])((?:\.\./)*[A-Za-z_.][\w.+-]*(?:/[\w.+-]+)+/?(?:#[\w-]+)?)")
BARE_RE = re.compile(r"(?<![\w./$<{-])([A-Za-z_][\w-]*\.(?:%s))(?![\w/<{(-])" % "|".join(CITED_EXT))
LINK_RE = re.compile(r"(?<!!)\[([^\]]*)\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
TEMPLATE_CHARS = set("<>{}*$%?[]|")


def repo_files(root):
    try:
        out = subprocess.run(["git", "-C", root, "ls-files", "-co", "--exclude-standard"], check=True,
                             capture_output=True, text=True).stdout.split("\n")
        files = [f for f in out if f and os.path.exists(os.path.join(root, f))]
        if files:
            return sorted(files)
    except (OSError, subprocess.CalledProcessError):
        pass
    files = []
    skip = {".git", "build", ".venv", "node_modules", "demo-out"}
    for d, dirs, names in os.walk(root):
        dirs[:] = [x for x in dirs if x not in skip and not x.startswith("build")]
        files += [os.path.relpath(os.path.join(d, n), root) for n in names]
    return sorted(files)


def slug(heading):
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip())  # links keep their text
    text = text.replace("`", "").lower()
    out = []
    for ch in text:
        cat = unicodedata.category(ch)
        if ch in " -_" or cat[0] in "LN" or cat == "Mn":
            out.append("-" if ch == " " else ch)
    return "".join(out)


def anchors_of(path, cache={}):
    if path not in cache:
        found, counts, fence = set(), {}, False
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.lstrip().startswith("```"):
                    fence = not fence
                    continue
                m = None if fence else re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
                if m:
                    s = slug(m.group(1))
                    n = counts.get(s, 0)
                    counts[s] = n + 1
                    found.add(s if n == 0 else f"{s}-{n}")
        cache[path] = found
    return cache[path]


def comment_lines(rel, text):
    """(line number, text) of the parts of `text` that are comments (or, in Markdown, everything)."""
    name = os.path.basename(rel)
    lines = text.split("\n")
    if rel.endswith(".md"):
        return list(enumerate(lines, 1))
    out = []
    if rel.endswith(SLASH_COMMENT):
        in_block = False
        for i, line in enumerate(lines, 1):
            if in_block:
                end = line.find("*/")
                out.append((i, line if end < 0 else line[:end]))
                in_block = end < 0
                continue
            code = re.sub(r'"(?:\\.|[^"\\])*"', '""', line)  # a // inside a string is no comment
            k = code.find("//")
            b = code.find("/*")
            if k >= 0 and (b < 0 or k < b):
                out.append((i, code[k + 2:]))
            elif b >= 0:
                end = code.find("*/", b + 2)
                out.append((i, code[b + 2:] if end < 0 else code[b + 2:end]))
                in_block = end < 0
        return out
    if rel.endswith(HASH_COMMENT) or name in HASH_NAMES:
        in_doc = False
        for i, line in enumerate(lines, 1):
            s = line.strip()
            if rel.endswith(".py") and (in_doc or s.startswith(('"""', "'''", 'r"""'))):
                out.append((i, line))
                quotes = s.count('"""') + s.count("'''")
                if in_doc:
                    in_doc = quotes == 0
                else:
                    in_doc = quotes == 1
                continue
            code = re.sub(r'"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])*\'', '""', line)
            k = code.find("#")
            if k >= 0 and not code[k:].startswith("#!"):
                out.append((i, code[k + 1:]))
        return out
    return []


class Checker:
    def __init__(self, root, files):
        self.root = root
        self.files = set(files)
        self.dirs = set()
        for f in files:
            d = os.path.dirname(f)
            while d:
                self.dirs.add(d)
                d = os.path.dirname(d)
        self.stems = {}
        for f in files:
            self.stems.setdefault(os.path.splitext(os.path.basename(f))[0], set()).add(os.path.basename(f))
        self.basenames = {os.path.basename(f) for f in files}
        self.names = self.basenames | {os.path.basename(d) for d in self.dirs}
        self.errors = []

    def exists(self, rel):
        rel = os.path.normpath(rel)
        return rel in self.files or rel in self.dirs or os.path.exists(os.path.join(self.root, rel))

    def error(self, rel, line, what):
        self.errors.append(f"{rel}:{line}: {what}")

    def check_links(self, rel, text):
        fence = False
        for i, line in enumerate(text.split("\n"), 1):
            if line.lstrip().startswith("```"):
                fence = not fence
                continue
            if fence:
                continue
            for m in LINK_RE.finditer(re.sub(r"`[^`]*`", "", line)):
                target = m.group(2)
                if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("//"):
                    continue  # http:, mailto:, ...
                path, _, anchor = target.partition("#")
                dest = os.path.normpath(os.path.join(os.path.dirname(rel), path)) if path else rel
                if path and not self.exists(dest):
                    self.error(rel, i, f"link to {target}: {dest} does not exist")
                    continue
                if anchor and dest.endswith(".md") and os.path.isfile(os.path.join(self.root, dest)):
                    if anchor not in anchors_of(os.path.join(self.root, dest)):
                        self.error(rel, i, f"link to {target}: {dest} has no heading with the anchor #{anchor}")

    def placeholder(self, component):
        return PLACEHOLDER_RE.match(component) and component not in self.names

    def stem_exists(self, rel, token):
        """`src/video/decoder`, `detect/folder_run`: a file of that path with some extension."""
        head, name = os.path.split(os.path.normpath(token))
        return name in self.stems and any(self.resolves(rel, os.path.join(head, n)) for n in self.stems[name])

    def resolves(self, rel, token):
        base = os.path.dirname(rel)
        for r in (base,) + INCLUDE_ROOTS:
            if self.exists(os.path.join(r, token)):
                return True
        return False

    def check_citations(self, rel, lineno, text):
        low = text.lower()
        for name in SPEC_NAMES + SPEC_PATHS:
            for m in re.finditer(re.escape(name), low):
                before = low[:m.start()]
                if name in SPEC_NAMES and re.search(r"[\w/.-]$", before):
                    continue  # part of a longer name
                self.error(rel, lineno, f"cites '{name}', a file outside the repository (restate it in docs/)")
        for m in PATH_RE.finditer(text):
            token = m.group(1).rstrip(".,:;")
            anchor_free = token.split("#")[0]
            if not anchor_free or TEMPLATE_CHARS & set(text[m.start():m.end() + 1]):
                continue
            first = anchor_free.split("/")[0]
            if "/" not in anchor_free.rstrip("/"):
                continue
            if anchor_free in EXTERNAL_PATHS or any(self.placeholder(c) for c in anchor_free.split("/")):
                continue
            if first in TOP or first in TOP_FILES:
                if not self.resolves(rel, anchor_free) and not self.stem_exists(rel, anchor_free):
                    self.error(rel, lineno, f"cites {anchor_free}, which does not exist")
                elif "#" in token and anchor_free.endswith(".md") and self.exists(anchor_free):
                    anchor = token.split("#", 1)[1]
                    if anchor not in anchors_of(os.path.join(self.root, anchor_free)):
                        self.error(rel, lineno, f"cites {token}: {anchor_free} has no heading with that anchor")
            elif re.search(r"\.(?:%s)$" % "|".join(CITED_EXT), anchor_free) and first in self.top_src_dirs():
                if not self.resolves(rel, anchor_free):
                    self.error(rel, lineno, f"cites {anchor_free}, which is under no source root "
                               f"({', '.join(r or '.' for r in INCLUDE_ROOTS)})")
            elif first == "pixood" and anchor_free.endswith(".h"):
                if not self.resolves(rel, anchor_free):
                    self.error(rel, lineno, f"cites {anchor_free}, which is no public header (include/pixood/)")
        for m in BARE_RE.finditer(text):
            name = m.group(1)
            if name in self.basenames or name in SPEC_NAMES:
                continue
            stem, ext = os.path.splitext(name)
            ours = sorted(n for n in self.stems.get(stem, ()) if n.endswith(CXX_EXT))
            if ext in CXX_EXT and ours:  # one of ours by its stem: a header cited that is only a .cpp, ...
                self.error(rel, lineno, f"cites {name}; the repository has {', '.join(ours)}")

    def top_src_dirs(self, cache=[]):
        if not cache:
            names = set()
            for r in ("src", "include", "tests", "python"):
                p = os.path.join(self.root, r)
                if os.path.isdir(p):
                    names |= {d for d in os.listdir(p) if os.path.isdir(os.path.join(p, d))}
            cache.append(names - set(TOP))
        return cache[0]


def check_tree(root, verbose=False):
    files = repo_files(root)
    checker = Checker(root, files)
    read = 0
    for rel in files:
        if rel.startswith(("tests/fixtures/", "tests/fuzz/corpus/")) and not rel.endswith("README.md"):
            continue
        try:
            with open(os.path.join(root, rel), encoding="utf-8") as f:
                text = f.read()
        except (UnicodeDecodeError, IsADirectoryError, FileNotFoundError):
            continue
        if rel.endswith(".md") and (rel == "README.md" or rel.startswith("docs/")):
            checker.check_links(rel, text)
        parts = comment_lines(rel, text)
        if parts:
            read += 1
            if verbose:
                print("read", rel)
        for lineno, part in parts:
            checker.check_citations(rel, lineno, part)
    return read, checker.errors


# The planted tree of --self-test: file -> text; lines ending in "BAD" must be reported, no other line.
PLANTED = {
    "README.md": "[docs](docs/a.md) [anchor](docs/a.md#two-words) [web](https://example.org/x.md)\n"
                 "[gone](docs/gone.md) BAD\n",
    "docs/a.md": "# Two words\n## Same\n## Same\n[dup](#same-1) [self](#two-words) [up](../README.md)\n"
                 "[bad anchor](#three-words) BAD\n[other file's anchor](b.md#nowhere) BAD\n"
                 "Cites `src/core/there.h`, `core/there.h`, `src/core/`, `docs/b.md`, `cmd_<name>.cpp`.\n"
                 "Cites `src/core/missing.h` BAD\nand the spec's pixood.md BAD\n",
    "docs/b.md": "# B\n```\n# not a heading\n```\n",
    "src/core/there.h": "// Restated in docs/a.md#two-words; follows dinov2/layers/block.py, vision_transformer.py.\n"
                        "int x = 0;  // see core/gone.h BAD\n"
                        "// registry.h is only a .cpp here BAD\n"
                        "const char* s = \"src/not/a/comment.h\";\n",
    "src/core/registry.cpp": "/* A block comment over lines: pixood/model.h is one,\n"
                             "   pixood/api.h is no public header BAD */\n",
    "scripts/tool.py": '"""Docstring citing scripts/gone.py BAD\nand tests/docs/ (a folder)."""\n'
                       "x = 'docs/gone.md'  # a string, not a comment; but this comment cites evaluation.md BAD\n",
    "tests/docs/keep.txt": "",
    "include/pixood/model.h": "// The anchor of a cited doc is checked too: docs/a.md#no-such-heading BAD\n",
}


def self_test():
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        for rel, text in PLANTED.items():
            os.makedirs(os.path.dirname(os.path.join(tmp, rel)) or tmp, exist_ok=True)
            with open(os.path.join(tmp, rel), "w", encoding="utf-8") as f:
                f.write(text)
        _, errors = check_tree(tmp)
    expected = {f"{rel}:{i}" for rel, text in PLANTED.items() for i, line in enumerate(text.split("\n"), 1)
                if line.endswith("BAD") or line.endswith("BAD */")}
    got = {":".join(e.split(":")[:2]) for e in errors}
    for e in errors:
        print("reported:", e)
    missed, extra = sorted(expected - got), sorted(got - expected)
    for m in missed:
        print(f"self-test: {m} plants a broken reference that was not reported")
    for x in extra:
        print(f"self-test: {x} was reported but is fine")
    print(f"check_links --self-test: {len(expected)} planted, {len(expected & got)} reported, "
          f"{len(extra)} false alarms")
    return 1 if missed or extra else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--source", help="the repository's root")
    ap.add_argument("--verbose", action="store_true", help="list the files read")
    ap.add_argument("--self-test", action="store_true", help="check the checker on planted references")
    args = ap.parse_args()
    if args.self_test:
        return self_test()
    if not args.source:
        ap.error("--source REPO (or --self-test) is required")
    read, errors = check_tree(os.path.abspath(args.source), args.verbose)
    for e in errors:
        print(e)
    print(f"check_links: {read} files read, {len(errors)} broken references")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
