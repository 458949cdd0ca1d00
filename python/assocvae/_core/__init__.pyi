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
__all__: list[str] = ['EngineError', 'cem', 'data', 'gmm', 'hardware_threads', 'ilqr', 'motion', 'robot', 'vae']
class EngineError(RuntimeError):
    pass
def hardware_threads() -> int:
    """
    Number of hardware threads the engine uses when threads=0.
    """
__version__: str = 'dev'
