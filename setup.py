"""The C extensions and package discovery live here; everything else is in pyproject.toml.

All are optional: without a C compiler the install still succeeds, ``vddo.task.TaskState``
uses its NumPy reference path (slower, same results to round-off), and ``vddo.dynamics.rk4_step``
and ``vddo.sim.simulate_phase_batch`` their NumPy arithmetic (same results bit for bit).
"""

from setuptools import Extension, find_packages, setup

# every package under vddo/ is discovered; robots/, urdf/ and examples/ sit at the top level of
# the repository and ship as vddo.robots, vddo.urdf, vddo.examples (package-dir in pyproject)
PACKAGES = [*find_packages(include=["vddo", "vddo.*"]), "vddo.robots", "vddo.urdf", "vddo.examples"]

setup(
    packages=PACKAGES,
    ext_modules=[
        Extension(
            "vddo.task._kernel",
            ["vddo/task/_kernel.c"],
            extra_compile_args=["-O2", "-std=c99"],
            optional=True,
        ),
        # no fused multiply-add: the C stages must equal rk4_step's NumPy branch bit for bit
        Extension(
            "vddo.dynamics._rk4",
            ["vddo/dynamics/_rk4.c"],
            extra_compile_args=["-O2", "-std=c99", "-ffp-contract=off"],
            optional=True,
        ),
        Extension(
            "vddo.sim._phase",
            ["vddo/sim/_phase.c"],
            extra_compile_args=["-O2", "-std=c99", "-ffp-contract=off"],
            optional=True,
        ),
    ],
)
