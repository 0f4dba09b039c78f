"""penpuppet: perform a 2D character with a pen and mirror it onto a real puppet.

Data flows pen -> pose -> puppet: ``rig`` holds the character model and its kinematics; the
command line (``cli``) and later the GUI sit on top and own no logic.
"""

__version__ = "0.1.0"
