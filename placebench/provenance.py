"""Provenance of a result: parameters, input checksums, package versions and the git commit."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = (
    "placebench", "numpy", "pandas", "opencv-python-headless", "ffmpeg-python", "imageio-ffmpeg",
    "pyarrow", "matplotlib", "scipy", "snakemake",
)


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed version of each package ("not installed" where absent)."""
    found = {}
    for name in names:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    found["python"] = platform.python_version()
    return found


PROJECT_ROOT = Path(__file__).resolve().parents[1]


def git_commit(repo: str | Path = PROJECT_ROOT) -> str:
    """The commit of ``repo``'s HEAD (by default placebench's own checkout), with ``-dirty`` if tracked files
    differ from it; "unknown" outside git (an installed, not checked-out, placebench)."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{commit}-dirty" if dirty else commit
