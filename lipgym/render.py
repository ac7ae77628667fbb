"""Offscreen rendering with a camera that tracks the pelvis (``MUJOCO_GL=egl`` on a CPU machine).

Shadows and reflections are off: with software OpenGL they cost ~3× the rest of a frame
(640×480: 0.39 s → 0.12 s per frame measured on the 2-core dev machine).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.robots import LoadedRobot

__all__ = ["TrackingRenderer"]


class TrackingRenderer:
    """A :class:`mujoco.Renderer` with a tracking camera on the robot's pelvis.

    Args:
        robot: the loaded robot.
        width, height: image size (pixels).
        distance, elevation, azimuth: camera placement (m, deg, deg).
        model: the model to draw (default ``robot.model``), e.g. a randomized copy.
    """

    def __init__(
        self,
        robot: LoadedRobot,
        width: int = 640,
        height: int = 480,
        distance: float = 2.8,
        elevation: float = -12.0,
        azimuth: float = 120.0,
        model: mujoco.MjModel | None = None,
    ) -> None:
        model = robot.model if model is None else model
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = robot.pelvis_id
        cam.distance = distance
        cam.elevation = elevation
        cam.azimuth = azimuth
        self.camera = cam

    def render(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        """One RGB frame (height, width, 3) of ``data``."""
        self.renderer.update_scene(data, camera=self.camera)
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
