"""Physics check of the writing motions: the arm writes the letter in MuJoCo, the ink is read back.

Needs the optional extra ``sim`` (MuJoCo): ``pip install 'assocvae[sim]'``.
The package imports without it; the names below import MuJoCo when first used.

* :func:`~assocvae.sim.model.writing_scene_xml` -- MJCF of the arm (from the
  URDF chain), the table whose top is the writing plane, the pen.
* :class:`~assocvae.sim.execute.WritingSimulator` -- executes a joint plan at
  1 kHz: inverse-dynamics feed-forward + joint PD, ink where the pen touches.
* :func:`~assocvae.sim.outputs.simulate_letters` -- what ``assocvae simulate``
  writes: ink images, scores, planned-vs-executed plots, a GIF of the arm.
"""

from __future__ import annotations

from ._mujoco import INSTALL_HINT, available, require
from .execute import Controller, Execution, WritingSimulator, ink_strokes, reference_trajectory, render_ink
from .model import JointLimits, SceneSpec, urdf_joint_limits, writing_scene_xml
from .outputs import NoRenderer, SimulatedLetter, paths_figure, render_video, score_execution, simulate_letters

__all__ = [
    "INSTALL_HINT",
    "available",
    "require",
    "Controller",
    "Execution",
    "WritingSimulator",
    "ink_strokes",
    "reference_trajectory",
    "render_ink",
    "JointLimits",
    "SceneSpec",
    "urdf_joint_limits",
    "writing_scene_xml",
    "NoRenderer",
    "SimulatedLetter",
    "paths_figure",
    "render_video",
    "score_execution",
    "simulate_letters",
]
