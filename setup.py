"""The compiled parts and package discovery live here; everything else is in pyproject.toml.

``vddo.core._core`` (C++17 on Pinocchio's and Eigen's own API, pybind11) builds against the
Pinocchio of the build environment: the ``pin`` wheel ships its headers and libraries under its
cmeel prefix, Eigen's headers come from ``cmeel-eigen`` (build requirements in pyproject.toml).
It is optional: where it cannot be built the install still succeeds and vddo runs its Python
twin (same results to round-off; a run says so in one line).
"""

import importlib.util
import sys
from pathlib import Path

from setuptools import Extension, find_packages, setup

# every package under vddo/ is discovered; robots/, urdf/ and examples/ sit at the top level of
# the repository and ship as vddo.robots, vddo.urdf, vddo.examples (package-dir in pyproject)
PACKAGES = [*find_packages(include=["vddo", "vddo.*"]), "vddo.robots", "vddo.urdf", "vddo.examples"]


def cmeel_prefix() -> Path | None:
    """site-packages/cmeel.prefix of the environment that has Pinocchio (``pin``) and Eigen's
    headers (``cmeel-eigen``): pip's isolated build environment, not the target environment whose
    ``pin`` (without ``cmeel-eigen``) is on sys.path too when vddo is reinstalled into it."""
    candidates = []
    spec = importlib.util.find_spec("pinocchio")
    origins = [Path(spec.origin)] if spec is not None and spec.origin else []
    for path in origins + [Path(p) for p in sys.path if p]:
        path = path.resolve()
        inside = [q for q in (path, *path.parents) if q.name == "cmeel.prefix"]
        candidates += inside[:1] or [path / "cmeel.prefix"]
    for prefix in candidates:
        if (prefix / "include/pinocchio").is_dir() and (prefix / "include/eigen3").is_dir():
            return prefix
    return None


def core_extension() -> list[Extension]:
    prefix = cmeel_prefix()
    try:
        import pybind11
    except ImportError:
        pybind11 = None
    if prefix is None or pybind11 is None or not (prefix / "include/eigen3").is_dir():
        print("vddo: the compiled core is not built (needs pin, cmeel-eigen and pybind11)")
        return []
    py = f"{sys.version_info.major}{sys.version_info.minor}"
    # the core's two translation units (headers per concept, docs/architecture.md) compile at
    # once, one per core (VDDO_BUILD_JOBS=1 for one at a time: half the peak memory)
    from pybind11.setup_helpers import ParallelCompile

    ParallelCompile("VDDO_BUILD_JOBS", default=2).install()
    return [
        Extension(
            "vddo.core._core",
            ["vddo/core/bindings.cpp", "vddo/core/loop.cpp"],
            depends=[str(p) for p in sorted(Path("vddo/core").glob("*.hpp"))],
            include_dirs=[
                str(prefix / "include"),
                str(prefix / "include/eigen3"),
                pybind11.get_include(),
            ],
            library_dirs=[str(prefix / "lib")],
            libraries=["pinocchio_default", f"boost_python{py}"],
            # Pinocchio's exported definitions (lib/cmake/pinocchio): the algorithms called with
            # its exported signatures come instantiated in libpinocchio_default
            define_macros=[
                ("NDEBUG", None),  # Eigen's bounds assertions off in the hot path
                ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
                ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
            ],
            # no fused multiply-add: the phase batch equals its NumPy twin bit for bit; no debug
            # information (-g0 after Python's own -g; the code is the same): it took a third of
            # the compile time and 3 GB of its peak memory
            extra_compile_args=[
                "-O2",
                "-std=c++17",
                "-fvisibility=hidden",
                "-ffp-contract=off",
                "-g0",
            ],
            # installed: site-packages/vddo/core/_core.so next to site-packages/cmeel.prefix;
            # in place (editable), the libraries are the ones `import pinocchio` loaded first
            extra_link_args=["-Wl,-rpath,$ORIGIN/../../cmeel.prefix/lib"],
            optional=True,
            language="c++",
        )
    ]


setup(
    packages=PACKAGES,
    ext_modules=core_extension(),
)
