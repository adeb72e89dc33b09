"""Synthetic scenes with complete ground truth: the project's embedded default data.

A textured ground plane seen by a static or moving camera, with textured objects that rest on
it until they start to move (or that enter the view). :func:`render` gives frames and exact
truth: camera homographies, dense flow, masks, boxes, identities, visibility and the frame at
which each object starts to move; :func:`save` writes them in standard formats.
"""

from kinetrack.synth._config import APPEARANCES, CAMERA_MOTIONS, DYNAMIC_TEXTURES, SceneConfig
from kinetrack.synth._render import SyntheticVideo, render
from kinetrack.synth._save import save

__all__ = ["APPEARANCES", "CAMERA_MOTIONS", "DYNAMIC_TEXTURES", "SceneConfig", "SyntheticVideo", "render", "save"]
