"""The optional C kernel of toolpath.arclength (everything else is declared in pyproject.toml)."""
from setuptools import Extension, setup

setup(ext_modules=[Extension("toolpath._arckernel", ["toolpath/_arckernel.c"], optional=True)])
