"""Compare the tables and leaderboards of two workflow runs byte for byte.

    python tools/compare_outputs.py REFERENCE_PROJECT PROJECT

Hashes (SHA-256) every file under ``results/tables/`` and ``site/`` (the leaderboards: every
page, table and figure the site holds) of both project folders and lists the files that differ or
exist in one only. A page names the git commit it was built from, so two commits' pages differ
there: a file whose only differences are 40-hex-digit commit names is listed as such. Exit status
0 when every file is byte-identical, 1 otherwise.
"""

from __future__ import annotations

import hashlib
import re
import sys
from pathlib import Path

COMPARED = ("results/tables", "site")
COMMIT = re.compile(rb"\b[0-9a-f]{40}\b")


def digests(project: Path) -> dict[str, str]:
    """Relative path -> SHA-256 of every compared file of ``project``."""
    found = {}
    for folder in COMPARED:
        for path in sorted((project / folder).rglob("*")):
            if path.is_file():
                found[str(path.relative_to(project))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def differences(reference: Path, project: Path) -> list[str]:
    """One line per file that is not byte-identical between the two projects."""
    first, second = digests(reference), digests(project)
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
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    reference, project = Path(argv[0]), Path(argv[1])
    compared = digests(reference)
    if not compared:
        print(f"{reference}: no files under {', '.join(COMPARED)}", file=sys.stderr)
        return 2
    found = differences(reference, project)
    for line in found:
        print(line)
    print(f"{len(compared) - sum(line.startswith('differs') for line in found)} of {len(compared)} files identical")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
