"""Builds the C cores: the kinematics (penpuppet/rig/: the pure solver ccd*.c and its CPython
binding _ccd.c), the RBF interpolator (penpuppet/perform/: rbf.c and its binding _rbf.c), the
live pose's arithmetic (penpuppet/perform/: compose.c and its binding _compose.c), the
renderer's shapes (penpuppet/render/: raster.c and its binding _raster.c) and the safety
limiter's step (penpuppet/puppet/: limit.c and its binding _limit.c); everything else is in
pyproject."""

from setuptools import Extension, setup

RIG = "penpuppet/rig"

setup(
    ext_modules=[
        Extension(
            "penpuppet.rig._ccd",
            sources=[f"{RIG}/{name}.c" for name in ("_ccd", "ccd", "ccd_sweep", "ccd_lsq")],
            depends=[f"{RIG}/ccd.h", f"{RIG}/ccd_internal.h"],
            extra_compile_args=["-O2", "-Wall", "-Wextra", "-Werror", "-std=c11"],
        ),
        Extension(
            "penpuppet.perform._rbf",
            sources=["penpuppet/perform/_rbf.c", "penpuppet/perform/rbf.c"],
            depends=["penpuppet/perform/rbf.h"],
            # -O3 vectorises the loops along rows; FMA where the machine has it
            extra_compile_args=[
                *("-O3", "-fno-math-errno", "-ffp-contract=fast"),
                *("-Wall", "-Wextra", "-Werror", "-std=c11"),
            ],
        ),
        Extension(
            "penpuppet.perform._compose",
            sources=["penpuppet/perform/_compose.c", "penpuppet/perform/compose.c"],
            depends=["penpuppet/perform/compose.h"],
            # no -ffast-math nor contraction: the numbers are keys.py's and layers.py's numpy's
            extra_compile_args=[
                *("-O2", "-ffp-contract=off"),
                *("-Wall", "-Wextra", "-Werror", "-std=c11"),
            ],
        ),
        Extension(
            "penpuppet.render._raster",
            sources=["penpuppet/render/_raster.c", "penpuppet/render/raster.c"],
            depends=["penpuppet/render/raster.h"],
            extra_compile_args=["-O2", "-Wall", "-Wextra", "-Werror", "-std=c11"],
        ),
        Extension(
            "penpuppet.puppet._limit",
            sources=["penpuppet/puppet/_limit.c", "penpuppet/puppet/limit.c"],
            depends=["penpuppet/puppet/limit.h"],
            # no -ffast-math nor contraction: the numbers are safety.py's, bit for bit
            extra_compile_args=[
                *("-O2", "-ffp-contract=off"),
                *("-Wall", "-Wextra", "-Werror", "-std=c11"),
            ],
        ),
    ]
)
