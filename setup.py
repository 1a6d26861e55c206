"""Build of the compiled SeqSLAM kernels; all other metadata lives in pyproject.toml.

The kernels are compiled for the baseline instruction set; faster paths (AVX2, AVX-512BW) are
compiled into the same module with per-function target attributes and chosen at run time, so
one build runs on any x86-64 or ARM machine. Floating-point contraction is disabled so that
every path performs the same IEEE operations.
"""

from setuptools import Extension, find_namespace_packages, setup

KERNEL_DIR = "placebench/adapters/seqslam"

setup(
    # The built-in adapters stay in the repository's top-level algorithms/ folder and are installed
    # as placebench.algorithms, so no generic top-level name is claimed.
    packages=[*find_namespace_packages(include=["placebench", "placebench.*"], exclude=["*.__pycache__"]),
              "placebench.algorithms"],
    package_dir={"placebench.algorithms": "algorithms"},
    ext_modules=[
        Extension(
            "placebench.adapters.seqslam._kernels",
            sources=[f"{KERNEL_DIR}/_kernels.c"],
            depends=[f"{KERNEL_DIR}/_sad_kernels.h", f"{KERNEL_DIR}/_float_kernels.h"],
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-math-errno", "-fno-strict-aliasing", "-Wno-psabi"],
        )
    ],
    package_data={"placebench.adapters.seqslam": ["*.h", "*.c"]},
)
