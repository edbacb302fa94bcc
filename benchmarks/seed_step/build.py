"""Build and import the C++ seed step (``seed_step``): ``load()`` returns the module.

The build goes to a cache folder outside the repository (``$ROBIN_SEED_STEP_BUILD``, else
``$XDG_CACHE_HOME/robin_pin/seed_step/<interpreter and library versions>``, XDG_CACHE_HOME
defaulting to ``~/.cache``) and is redone only when ``seed_step.cpp`` or ``CMakeLists.txt``
change (a stamp holds their hash). It needs the bench extra: nanobind, cmeel-eigen, cmake
and ninja (``pip install -e ".[bench]"``); pinocchio's C++ library comes with pin
(libpinocchio). One job (``-j1``) by default; ``jobs`` changes that.

    python benchmarks/seed_step/build.py [--force] [--jobs N]
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCES = ("seed_step.cpp", "CMakeLists.txt")
MODULE = "seed_step"


class BuildError(RuntimeError):
    """The C++ seed step could not be configured or built (the message has cmake's tail)."""


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for package in ("libpinocchio", "nanobind", "cmeel-eigen"):
        try:
            out.append(f"{package}={version(package)}")
        except PackageNotFoundError:
            out.append(f"{package}=none")
    return ";".join(out)


def build_dir() -> Path:
    """Where the module is built for this interpreter and these library versions."""
    if os.environ.get("ROBIN_SEED_STEP_BUILD"):
        return Path(os.environ["ROBIN_SEED_STEP_BUILD"])
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    key = hashlib.sha256(f"{sys.executable}|{sys.version}|{_versions()}".encode()).hexdigest()
    tag = f"{sys.implementation.cache_tag}-{key[:12]}"
    return cache / "robin_pin" / "seed_step" / tag


def source_hash() -> str:
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update(name.encode() + b"\0" + (HERE / name).read_bytes() + b"\0")
    digest.update(_versions().encode())
    return digest.hexdigest()


def _tool(name: str) -> str | None:
    """cmake or ninja: on PATH, else from its PyPI package."""
    found = shutil.which(name)
    if found:
        return found
    with contextlib.suppress(ImportError, AttributeError):
        module = __import__(name)
        folder = module.CMAKE_BIN_DIR if name == "cmake" else module.BIN_DIR
        candidate = Path(folder) / name
        if candidate.exists():
            return str(candidate)
    return None


def missing_requirements() -> list[str]:
    """What the build lacks (empty: it can run)."""
    missing = []
    if importlib.util.find_spec("nanobind") is None:
        missing.append("nanobind")
    if _tool("cmake") is None:
        missing.append("cmake")
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    if not (prefix / "lib" / "cmake" / "pinocchio").is_dir():
        missing.append("libpinocchio (cmeel.prefix/lib/cmake/pinocchio)")
    if not (prefix / "include" / "eigen3").is_dir():
        missing.append("cmeel-eigen")
    return missing


def _module_file(folder: Path) -> Path | None:
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    path = folder / f"{MODULE}{suffix}"
    return path if path.exists() else None


def _run(command: list[str], log) -> None:
    done = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log.write(f"$ {' '.join(command)}\n{done.stdout}\n")
    if done.returncode != 0:
        tail = "\n".join(done.stdout.strip().splitlines()[-25:])
        raise BuildError(f"{' '.join(command[:2])} failed:\n{tail}")


@contextlib.contextmanager
def _locked(folder: Path):
    """One builder at a time per folder (bench cases and tests may start together)."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "w") as lock:
        try:
            import fcntl

            fcntl.flock(lock, fcntl.LOCK_EX)
        except ImportError:  # not POSIX: no lock
            pass
        yield


def build(force: bool = False, jobs: int = 1, verbose: bool = False) -> Path:
    """The built module's file, building it if the sources changed (or ``force``)."""
    missing = missing_requirements()
    if missing:
        raise BuildError(f"missing: {', '.join(missing)} (pip install -e '.[bench]')")
    folder = build_dir()
    with _locked(folder):
        stamp = folder / "sources.sha256"
        wanted = source_hash()
        built = _module_file(folder)
        if not force and built and stamp.exists() and stamp.read_text().strip() == wanted:
            return built
        cmake = _tool("cmake")
        configure = [cmake, "-S", str(HERE), "-B", str(folder), "-DCMAKE_BUILD_TYPE=Release"]
        configure.append(f"-DPython_EXECUTABLE={sys.executable}")
        ninja = _tool("ninja")
        if ninja and not (folder / "CMakeCache.txt").exists():
            configure += ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={ninja}"]
        with open(folder / "build.log", "w") as log:
            if verbose:
                print(f"building {MODULE} in {folder}", file=sys.stderr)
            _run(configure, log)
            _run([cmake, "--build", str(folder), "--parallel", str(jobs)], log)
        built = _module_file(folder)
        if built is None:
            raise BuildError(f"the build made no {MODULE} module in {folder}")
        stamp.write_text(wanted + "\n")
        return built


def load(force: bool = False, jobs: int = 1, verbose: bool = False):
    """The ``seed_step`` module, built if needed and imported from the build folder."""
    if MODULE in sys.modules and not force:
        return sys.modules[MODULE]
    path = build(force, jobs, verbose)
    import pinocchio  # noqa: F401  (loads libpinocchio and its dependencies first)

    spec = importlib.util.spec_from_file_location(MODULE, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[MODULE] = module
    return module


def make(robot, pipe_radius: float, obstacles=(), **options):
    """A ``seed_step.SeedStep`` for a robin_pin robot (``robot.model``), ``obstacles`` with
    ``l``, ``z``, ``radius``, ``weight`` and MatlabStyleJog's keyword options."""
    import numpy as np

    module = load()
    rows = np.array([(o.l, o.z, o.radius, o.weight) for o in obstacles], dtype=float)
    return module.SeedStep(
        robot.model.saveToString(),
        float(pipe_radius),
        rows.reshape(-1, 4),
        float(options.get("h_star", 0.08)),
        np.atleast_1d(np.asarray(options.get("height_weights", 1.0), dtype=float)),
        np.atleast_1d(np.asarray(options.get("obstacle_weights", 1.0), dtype=float)),
        float(options.get("margin", 0.02)),
        float(options.get("null_space_gain", 1.0)),
    )


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--jobs", type=int, default=1, help="parallel compile jobs")
    args = parser.parse_args(argv)
    module = load(args.force, args.jobs, verbose=True)
    print(f"{module.__file__} (pinocchio {module.PINOCCHIO_VERSION})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
