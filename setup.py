"""Only the compiled task-state kernel lives here; everything else is in pyproject.toml.

The extension is optional: without a C compiler the install still succeeds and
``vddo.task.TaskState`` uses its NumPy reference path (slower, same results to round-off).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "vddo.task._kernel",
            ["vddo/task/_kernel.c"],
            extra_compile_args=["-O2", "-std=c99"],
            optional=True,
        )
    ]
)
