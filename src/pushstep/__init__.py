"""pushstep: physics-based humanoids that recover balance from pushes, and dense crowds of them."""
import os as _os

# MuJoCo picks its OpenGL backend when first imported; offscreen EGL works on headless machines.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
