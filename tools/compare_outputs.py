"""Compare the tables and leaderboards of two workflow runs byte for byte.

    python tools/compare_outputs.py REFERENCE_PROJECT PROJECT [--benchmark NAME]

Hashes (SHA-256) every file under ``results/tables/`` and ``site/`` (the leaderboards: every
page, table and figure the site holds) of both project folders and lists the files that differ or
exist in one only; with ``--benchmark NAME``, only that benchmark's tables and site folder (the
site's index lists every benchmark a project ran). A page names the git commit it was built from
(``-dirty`` when the checkout had changes), so two commits' pages differ there: a file whose only
differences are commit names is listed as such. Exit status 0 when every file is byte-identical,
1 otherwise.
"""

from __future__ import annotations

import hashlib
import re
import sys
from pathlib import Path

COMPARED = ("results/tables", "site")
COMMIT = re.compile(rb"\b[0-9a-f]{40}(-dirty)?")


def digests(project: Path, *, benchmark: str | None = None) -> dict[str, str]:
    """Relative path -> SHA-256 of every compared file of ``project`` (of one benchmark's folders)."""
    found = {}
    for folder in COMPARED if benchmark is None else (f"{folder}/{benchmark}" for folder in COMPARED):
        for path in sorted((project / folder).rglob("*")):
            if path.is_file():
                found[str(path.relative_to(project))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def differences(reference: Path, project: Path, *, benchmark: str | None = None) -> list[str]:
    """One line per file that is not byte-identical between the two projects."""
    first, second = digests(reference, benchmark=benchmark), digests(project, benchmark=benchmark)
    lines = []
    for name in sorted(set(first) | set(second)):
        if name not in second:
            lines.append(f"only in {reference}: {name}")
        elif name not in first:
            lines.append(f"only in {project}: {name}")
        elif first[name] != second[name]:
            same_but_commit = (COMMIT.sub(b"COMMIT", (reference / name).read_bytes())
                               == COMMIT.sub(b"COMMIT", (project / name).read_bytes()))
            lines.append(f"differs{' only in the git commit' if same_but_commit else ''}: {name}")
    return lines


def main(argv: list[str]) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Compare two runs' tables and leaderboards byte for byte.")
    parser.add_argument("reference", type=Path, help="the reference project folder")
    parser.add_argument("project", type=Path, help="the project folder to compare with it")
    parser.add_argument("--benchmark", help="compare only this benchmark's tables and site folder")
    args = parser.parse_args(argv)
    compared = digests(args.reference, benchmark=args.benchmark)
    if not compared:
        print(f"{args.reference}: no files to compare", file=sys.stderr)
        return 2
    found = differences(args.reference, args.project, benchmark=args.benchmark)
    for line in found:
        print(line)
    identical = len(compared) - sum(not line.startswith(f"only in {args.project}") for line in found)
    print(f"{identical} of {len(compared)} files byte-identical")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
