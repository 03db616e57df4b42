"""Up-front dependency checks for the scripts in this folder: a missing or too old package is one clear line
naming what to install, not an ImportError traceback halfway through (docs/errors.md)."""
import importlib.metadata
import importlib.util
import re
import sys

# PyPI distribution names of the import names the scripts use.
_DIST = {"yaml": "pyyaml", "PIL": "pillow", "sklearn": "scikit-learn"}


def _version_tuple(text):
    return tuple(int(x) for x in re.findall(r"\d+", text.split("+")[0])[:3])


def require(script, *specs):
    """specs: "numpy>=1.22", "torch>=1.13", "yaml" ...; exits with status 2 and one line per problem."""
    problems = []
    for spec in specs:
        name, _, minimum = spec.partition(">=")
        if importlib.util.find_spec(name) is None:
            problems.append(f"{_DIST.get(name, name)}{' >= ' + minimum if minimum else ''} is not installed")
            continue
        if minimum:
            try:
                found = importlib.metadata.version(_DIST.get(name, name))
            except importlib.metadata.PackageNotFoundError:
                try:
                    found = getattr(__import__(name), "__version__", "0")
                except ImportError as e:
                    problems.append(f"{_DIST.get(name, name)} cannot be imported ({e})")
                    continue
            if _version_tuple(found) < _version_tuple(minimum):
                problems.append(f"{_DIST.get(name, name)} {found} is too old (needs >= {minimum})")
    if problems:
        for p in problems:
            print(f"error: {script}: {p}", file=sys.stderr)
        print("error: install the reference environment: pip install -r scripts/requirements-reference.txt "
              "(see its comments for the packages installed separately)", file=sys.stderr)
        sys.exit(2)
