"""Record the golden fingerprints of tests/test_golden.py into tests/golden/loops.json.

    python tests/record_golden.py                 # every case
    python tests/record_golden.py CASE [CASE ...]  # these cases only
    python tests/record_golden.py --check         # compare only, write nothing (exit 1 if any differ)

A record is a claim that the code it was made from is the reference, so recording refuses to
run under CI (CI=true) and on a tree with changes to tracked or untracked files other than the
record itself (commit first: the record then names a commit). It prints each case whose keys
changed, with the keys, and the cases added or unchanged.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RECORD = "tests/golden/loops.json"


def refusal(environ: dict, porcelain: str) -> str | None:
    """Why recording must not run here (None when it may): CI, or a tree that is not a commit.
    ``porcelain``: the output of ``git status --porcelain``."""
    if str(environ.get("CI", "")).lower() in ("1", "true", "yes"):
        return "refusing to record golden fingerprints under CI (CI=true): records are made by hand"
    dirty = [line[3:] for line in porcelain.splitlines() if line.strip() and line[3:].strip() != RECORD]
    if dirty:
        shown = ", ".join(dirty[:5]) + (" ..." if len(dirty) > 5 else "")
        return (f"refusing to record on a tree that differs from its commit ({shown}): commit the code "
                "the record is made from first")
    return None


def changed_keys(old: dict | None, new: dict) -> list[str]:
    if old is None:
        return ["(new case)"]
    return sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))


def main(argv: list[str]) -> int:
    check = "--check" in argv
    names = [a for a in argv if not a.startswith("--")]
    if not check:
        porcelain = subprocess.run(["git", "status", "--porcelain"], cwd=HERE.parent, capture_output=True,
                                   text=True, check=True).stdout
        reason = refusal(dict(os.environ), porcelain)
        if reason:
            print(reason, file=sys.stderr)
            return 2
    sys.path.insert(0, str(HERE))
    import test_golden as golden

    unknown = [n for n in names if n not in golden.CASES]
    if unknown:
        print(f"unknown cases: {', '.join(unknown)}", file=sys.stderr)
        return 2
    data = json.loads(golden.GOLDEN.read_text()) if golden.GOLDEN.exists() else {}
    differ = 0
    for name in names or sorted(golden.CASES):
        new = golden.fingerprint(golden.CASES[name])
        keys = changed_keys(data.get(name), new)
        differ += bool(keys)
        print(f"{name}: {'changed ' + ', '.join(keys) if keys else 'unchanged'}")
        data[name] = new
    stale = sorted(set(data) - set(golden.CASES))
    for name in stale:
        print(f"{name}: no longer a case, removed")
        del data[name]
    if check:
        return 1 if differ or stale else 0
    golden.GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {golden.GOLDEN}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
