"""
assocvae's compiled engine (private: use the assocvae package)
"""
from __future__ import annotations
from . import robot
from . import vae
from . import cem
from . import data
from . import gmm
from . import ilqr
from . import motion
__all__: list[str] = ['EngineError', 'cem', 'data', 'gmm', 'hardware_simd_level', 'hardware_threads', 'ilqr', 'motion', 'robot', 'simd_level', 'vae']
class EngineError(RuntimeError):
    pass
def hardware_simd_level() -> str:
    """
    The best vector instruction set this CPU has, ignoring ASSOCVAE_ISA.
    """
def hardware_threads() -> int:
    """
    Number of hardware threads the engine uses when threads=0.
    """
def simd_level() -> str:
    """
    Vector instruction set the engine's kernels use: 'avx512', 'avx2' or 'generic' (the CPU's best, capped by the ASSOCVAE_ISA environment variable at the first call).
    """
__version__: str = 'dev'
