#!/usr/bin/env python3
"""Check that DBC files load in cantools in strict mode without any warning.

Usage: python3 tools/check_dbc.py FILE.dbc [FILE.dbc ...]

A file passes when cantools.database.load_file(strict=True) succeeds and
nothing is logged (any level from WARNING up), warned (Python warnings) or
printed to stdout/stderr while loading. Exit status: 0 all pass, 1 a file
fails, 2 bad usage or cantools missing (with a message saying how to install).
"""

import contextlib
import io
import logging
import sys
import warnings


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records = []

    def emit(self, record):
        self.records.append(record)


def check(path, cantools):
    """Return a list of problems found loading `path` (empty when clean)."""
    problems = []
    handler = _Collect()
    root = logging.getLogger()
    root.addHandler(handler)
    old_level = root.level
    root.setLevel(logging.WARNING)
    out, err = io.StringIO(), io.StringIO()
    try:
        with warnings.catch_warnings(record=True) as caught, \
                contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            warnings.simplefilter("always")
            try:
                db = cantools.database.load_file(path, strict=True)
            except Exception as e:  # noqa: BLE001 - any load error fails the check
                problems.append(f"load error: {type(e).__name__}: {e}")
                db = None
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)
    problems += [f"logged {r.levelname}: {r.getMessage()}" for r in handler.records]
    problems += [f"warning: {w.category.__name__}: {w.message}" for w in caught]
    if out.getvalue().strip():
        problems.append(f"printed to stdout: {out.getvalue().strip()}")
    if err.getvalue().strip():
        problems.append(f"printed to stderr: {err.getvalue().strip()}")
    if db is not None and not db.messages:
        problems.append("no messages")
    return problems, db


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    try:
        import cantools  # noqa: PLC0415 - report a missing install clearly
    except ImportError:
        print("check_dbc.py: the Python package 'cantools' is not installed; "
              "install it with: python3 -m pip install cantools", file=sys.stderr)
        return 2
    failed = False
    for path in argv[1:]:
        problems, db = check(path, cantools)
        if problems:
            failed = True
            for p in problems:
                print(f"{path}: {p}", file=sys.stderr)
        else:
            print(f"{path}: OK ({len(db.messages)} messages, "
                  f"{sum(len(m.signals) for m in db.messages)} signals, "
                  f"cantools {cantools.__version__})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
