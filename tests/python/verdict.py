"""The checkers' common ending: each error as a FAIL line on stderr, or OK on stdout."""

import sys


def report(errors):
    """Prints the verdict on `errors`; the exit code (1 when there is any)."""
    for e in errors:
        print("FAIL:", e, file=sys.stderr)
    if not errors:
        print("OK")
    return 1 if errors else 0
