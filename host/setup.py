"""Builds the C core of the kinematics (penpuppet/rig/_ccd.c); everything else is in pyproject."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "penpuppet.rig._ccd",
            sources=["penpuppet/rig/_ccd.c"],
            extra_compile_args=["-O2", "-Wall", "-Wextra", "-Werror", "-std=c11"],
        )
    ]
)
