"""The optional C kernels of toolpath.arclength, toolpath.certify, toolpath.motion.feed and
toolpath.gcode.arcfit (the rest is in pyproject.toml)."""
from setuptools import Extension, setup

# sqrt without the errno branch, so that the node loops vectorize (GCC 12 ignores the file's own
# `#pragma GCC optimize("no-math-errno")`); the results are the same.
ARC_FLAGS = ["-fno-math-errno"]

setup(ext_modules=[Extension("toolpath._arckernel", ["toolpath/_arckernel.c"], optional=True,
                             extra_compile_args=ARC_FLAGS, depends=["toolpath/_strictfp.h"]),
                   Extension("toolpath._broadphase", ["toolpath/_broadphase.c"], optional=True),
                   Extension("toolpath._feedkernel", ["toolpath/_feedkernel.c"], optional=True),
                   Extension("toolpath._arcfit", ["toolpath/_arcfit.c"], optional=True,
                             depends=["toolpath/_strictfp.h"])])
