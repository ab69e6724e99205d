"""FMU builds shared by the test session's workers (pytest-xdist) and by later sessions.

    d = cached_build("fmu-host", lambda out: build_all(out, native="host"))

builds once into build/test-cache/<name>-<digest>/ under a file lock: a second worker asking
for the same build waits and takes the finished folder. The digest covers everything a build
reads: the plate3dof package (src/plate3dof, which the pythonfmu FMUs bundle), fmu_src/, the
versions of the tools that write the FMUs (pythonfmu, ziglang, fmpy's FMI headers, lxml) and the
Python; the builds are deterministic (the same sources give the same bytes, tests/
test_fmu_build.py and test_native_fmu.py check it), so a cached FMU is the FMU a fresh build
would give. PLATE3DOF_TEST_CACHE=0 builds afresh into the session's temporary folder.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import shutil
import sys
from contextlib import contextmanager
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Callable, Iterator

from plate3dof.paths import PACKAGE, build_dir, fmu_src

TOOLS = ("pythonfmu", "ziglang", "fmpy", "lxml")


def cache_root() -> Path:
    return build_dir() / "test-cache"


def enabled() -> bool:
    return os.environ.get("PLATE3DOF_TEST_CACHE", "1").strip() not in ("0", "false", "no")


@lru_cache(maxsize=None)
def sources_digest() -> str:
    """sha256 over every file a build reads and the versions of the tools that build."""
    h = hashlib.sha256()
    for base in (PACKAGE, fmu_src()):
        for p in sorted(base.rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc":
                h.update(str(p.relative_to(base)).encode() + b"\0" + p.read_bytes() + b"\0")
    for name in TOOLS:
        try:
            h.update(f"{name}={metadata.version(name)}\0".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name}=none\0".encode())
    h.update(f"{sys.version}\0{platform.machine()}\0{sys.platform}".encode())
    return h.hexdigest()


@contextmanager
def file_lock(path: Path) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def cached_build(name: str, build: Callable[[Path], object], fallback: Path | None = None) -> Path:
    """The folder `build(folder)` fills, built once per digest (see the module's docstring).
    With the cache off, build into `fallback` (a temporary folder) instead."""
    if not enabled():
        if fallback is None:
            raise ValueError("cached_build: the cache is off (PLATE3DOF_TEST_CACHE=0) and no fallback")
        build(fallback)
        return fallback
    root = cache_root()
    done = root / f"{name}-{sources_digest()[:16]}"
    if (done / ".complete").exists():
        return done
    with file_lock(root / f"{name}.lock"):
        if (done / ".complete").exists():   # another worker built it while this one waited
            return done
        for old in root.glob(f"{name}-*"):   # other digests: stale
            shutil.rmtree(old, ignore_errors=True)
        tmp = root / f".{name}-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        build(tmp)
        (tmp / ".complete").write_text(sources_digest() + "\n")
        os.replace(tmp, done)
    return done


def copy_of(cached: Path, dest: Path) -> Path:
    """A private copy for one session (tests may write beside the FMUs; the cache stays as
    built)."""
    shutil.copytree(cached, dest, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".complete"))
    return dest
