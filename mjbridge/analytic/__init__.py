"""The analytic reference engine: the paper's equations, compiled.

numba's on-disk cache only notices changes to the file that defines a compiled function, not to
the functions it calls and the constants it reads in other files (hybrid.py, controller.py, the
shared vocabulary in core.py; the MuJoCo engine's native loop calls kernels.py). The cache
therefore lives in a directory named after a hash of all compiled sources, so that any change
recompiles.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

# Relative to this package; a pattern stands for every file it matches (each surface kind's
# module: its kind code, vector slots and compiled motion are read by the compiled flow).
_SOURCES = ("../core.py", "hybrid.py", "fast.py", "individual.py", "deck.py", "../controller.py",
            "../lateral.py", "../surfaces/*.py", "../walkers/*.py", "../mujoco/kernels.py",
            "../mujoco/native.py", "../mujoco/jumps.py", "../mujoco/body_legs.py",
            "../mujoco/body_pelvis.py", "../mujoco/body_jointed.py", "../mujoco/bodies.py")


def source_files() -> list[Path]:
    """The compiled physics sources, in a fixed order."""
    here = Path(__file__).resolve().parent
    files: list[Path] = []
    for name in _SOURCES:
        files += sorted(here.glob(name)) if "*" in name else [here / name]
    return files


def source_digest() -> str:
    """Hash of the compiled physics sources (changes whenever the dynamics code does)."""
    digest = hashlib.sha256()
    for path in source_files():
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> Path | None:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    path = base / "mjbridge" / f"numba-{numba.__version__}-{source_digest()}"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path


if not os.environ.get("NUMBA_CACHE_DIR"):
    _dir = _cache_dir()
    if _dir is not None:
        numba.config.CACHE_DIR = str(_dir)
