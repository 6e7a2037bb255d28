"""Only the two C extensions live here; everything else is in pyproject.toml.

Both are optional: without a C compiler the install still succeeds, ``vddo.task.TaskState``
uses its NumPy reference path (slower, same results to round-off) and ``vddo.sim.rk4_step``
its NumPy stage arithmetic (same results bit for bit).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "vddo.task._kernel",
            ["vddo/task/_kernel.c"],
            extra_compile_args=["-O2", "-std=c99"],
            optional=True,
        ),
        # no fused multiply-add: the C stages must equal rk4_step's NumPy branch bit for bit
        Extension(
            "vddo._rk4",
            ["vddo/_rk4.c"],
            extra_compile_args=["-O2", "-std=c99", "-ffp-contract=off"],
            optional=True,
        ),
    ]
)
