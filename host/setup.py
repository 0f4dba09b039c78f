"""Builds the C cores: the kinematics (penpuppet/rig/) and the RBF interpolator (penpuppet/perform/).

Everything else is in pyproject.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "penpuppet.rig._ccd",
            sources=["penpuppet/rig/_ccd.c"],
            extra_compile_args=["-O2", "-Wall", "-Wextra", "-Werror", "-std=c11"],
        ),
        Extension(
            "penpuppet.perform._rbf",
            sources=["penpuppet/perform/_rbf.c", "penpuppet/perform/rbf.c"],
            depends=["penpuppet/perform/rbf.h"],
            # -O3 vectorises the loops along rows; FMA where the machine has it
            extra_compile_args=["-O3", "-fno-math-errno", "-ffp-contract=fast", "-Wall", "-Wextra", "-Werror", "-std=c11"],
        ),
    ]
)
