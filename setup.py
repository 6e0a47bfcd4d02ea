"""The optional C kernels of toolpath.arclength and toolpath.certify (the rest is in pyproject.toml)."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("toolpath._arckernel", ["toolpath/_arckernel.c"], optional=True),
                   Extension("toolpath._broadphase", ["toolpath/_broadphase.c"], optional=True)])
