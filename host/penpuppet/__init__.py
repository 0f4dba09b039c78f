"""penpuppet: perform a 2D character with a pen and mirror it onto a real puppet.

Data flows pen -> pose -> puppet: ``rig`` holds the character model and its kinematics; the
command line (``cli``) and later the GUI sit on top and own no logic.
"""

import os

__version__ = "0.1.0"

# Our matrices are small (tens to hundreds of keys, a few dozen joints) and the output loop must
# keep its period: BLAS threads only cost here, spinning up per call and fighting the output
# thread for the cores (a 103x103 solve took 180 ms on a busy two-core machine, 0.2 ms on one
# thread). Set before numpy loads; a user's own setting wins.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
del _name
