"""``python -m vddo.core.cmake_args``: the two folders a CMake build of the C++ library needs, as
``-D`` options (``vddo_DIR``: vddo's CMake config; ``CMAKE_PREFIX_PATH``: the pin wheel's cmeel
prefix with Pinocchio, Boost, Eigen and the URDF headers). See examples/cpp/CMakeLists.txt."""

from __future__ import annotations

from pathlib import Path


def config_dir() -> Path:
    """vddo's CMake config folder (``vddo-config.cmake``) in the installed package."""
    return Path(__file__).resolve().parent / "cmake"


def cmeel_prefix() -> Path:
    """The cmeel prefix of the ``pin`` wheel vddo runs with."""
    import pinocchio

    path = Path(pinocchio.__file__).resolve()
    for p in path.parents:
        if (p / "cmeel.prefix").is_dir():
            return p / "cmeel.prefix"
        if p.name == "cmeel.prefix":
            return p
    raise FileNotFoundError(f"no cmeel.prefix above {path}")


def cmake_args() -> list[str]:
    return [f"-Dvddo_DIR={config_dir()}", f"-DCMAKE_PREFIX_PATH={cmeel_prefix()}"]


if __name__ == "__main__":
    print(" ".join(cmake_args()))
