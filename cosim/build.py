"""Build the project's FMUs with pythonfmu, rebuilding only those whose sources changed.

Each FMU is ``fmus/<name>/``: a pure-physics package plus the adapter ``<name>.py``. The FMU's
resources hold the adapter at top level (pythonfmu imports it by file name) and the physics
under ``resources/fmus/<name>/`` together with ``fmus/fmi_base.py``, so the adapter's imports are
the same inside the FMU as in the project. ``fmus`` is a namespace package: several FMUs loaded
into one Python process then share it without shadowing each other.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from importlib.metadata import version
from pathlib import Path

FMU_NAMES = ("vehicle9dof", "tyre_mf", "conventional_damper", "his_hydraulics", "manoeuvre")
FMUS_DIR = Path(__file__).resolve().parent.parent / "fmus"
DEFAULT_BUILD_DIR = Path("build") / "fmus"
_SOURCE_SUFFIXES = (".py", ".tir", ".html", ".css", ".md", ".toml", ".json")


def _sources(name: str) -> list[Path]:
    folder = FMUS_DIR / name
    files = [FMUS_DIR / "fmi_base.py"]
    files += sorted(p for p in folder.rglob("*")
                    if p.is_file() and p.suffix in _SOURCE_SUFFIXES and "__pycache__" not in p.parts)
    return files


def source_hash(name: str) -> str:
    """Hash of everything that goes into the FMU, including the pythonfmu version."""
    digest = hashlib.sha256(f"pythonfmu {version('pythonfmu')}\n".encode())
    for path in _sources(name):
        digest.update(str(path.relative_to(FMUS_DIR)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _stage(name: str, stage: Path) -> Path:
    """Copy the physics package (not the adapter) into ``stage/fmus`` and return that folder."""
    pkg = stage / "fmus"
    (pkg / name).mkdir(parents=True)
    shutil.copy2(FMUS_DIR / "fmi_base.py", pkg / "fmi_base.py")
    for path in _sources(name)[1:]:
        rel = path.relative_to(FMUS_DIR / name)
        if rel == Path(f"{name}.py"):
            continue
        (pkg / name / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, pkg / name / rel)
    return pkg


def build_fmu(name: str, build_dir: Path = DEFAULT_BUILD_DIR, force: bool = False) -> Path:
    """Build ``build_dir/<name>.fmu`` unless it is up to date; return its path."""
    from pythonfmu.builder import FmuBuilder

    if name not in FMU_NAMES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_NAMES)}")
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    target = build_dir / f"{name}.fmu"
    stamp = build_dir / f"{name}.sha256"
    digest = source_hash(name)
    if not force and target.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return target
    with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
        tmp = Path(tmp)
        pkg = _stage(name, tmp / "stage")
        docs = FMUS_DIR / name / "documentation"
        out = FmuBuilder.build_FMU(FMUS_DIR / name / f"{name}.py", dest=tmp / f"{name}.fmu",
                                   project_files=[pkg],
                                   documentation_folder=docs if docs.is_dir() else None)
        partial = build_dir / f".{name}.fmu.part"
        shutil.copyfile(out, partial)
        os.replace(partial, target)
    stamp.write_text(digest + "\n")
    return target


def build_all(build_dir: Path = DEFAULT_BUILD_DIR, force: bool = False,
              names: tuple[str, ...] = FMU_NAMES) -> dict[str, Path]:
    """Build every FMU that exists in the source tree; return name -> path."""
    return {n: build_fmu(n, build_dir, force) for n in names if (FMUS_DIR / n / f"{n}.py").exists()}
