"""The robot on the page: one viser frame per body, its geoms' meshes inside it.

:meth:`RobotDrawing.update` moves only the body frames (position and orientation from
MuJoCo's forward kinematics of ``q``), so a display frame costs one small message per
moving body, whatever the meshes weigh.
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser

from .geoms import floor_height, geom_meshes

FLOOR_SIZE = 4.0
"""Side of the drawn floor grid (m)."""
AMBIENT_INTENSITY = 1.5
"""Strength of the ambient light (three.js units; viser's own lights stay on)."""


class RobotDrawing:
    """Draws ``model``'s geoms and the floor into ``scene`` under ``/robot``.

    Args:
        scene: A viser scene (``server.scene``: every tab sees it).
        model: The MuJoCo model drawn (its own MjData is used for the kinematics).
    """

    def __init__(self, scene: viser.SceneApi, model: mujoco.MjModel):
        self.model = model
        self._data = mujoco.MjData(model)
        self._visible = True
        meshes = geom_meshes(model)
        self._bodies = sorted({m.body for m in meshes})
        self._frames = {
            b: scene.add_frame(f"/robot/{self._body_name(b)}", show_axes=False)
            for b in self._bodies
        }
        for m in meshes:
            scene.add_mesh_simple(
                f"/robot/{self._body_name(m.body)}/{m.name}",
                m.vertices,
                m.faces,
                color=m.rgb,
                opacity=None if m.opacity >= 1.0 else m.opacity,
                position=m.position,
                wxyz=m.wxyz,
            )
        # No image-based light: it washes the MJCF's pale greys out to white, and its
        # prefiltering takes seconds on a software renderer. Viser's default lights
        # and an ambient term instead.
        scene.configure_environment_map(None)
        scene.add_light_ambient("/light/ambient", intensity=AMBIENT_INTENSITY)
        z = floor_height(model)
        if z is not None:
            scene.add_grid(
                "/floor",
                FLOOR_SIZE,
                FLOOR_SIZE,
                cell_size=0.1,
                section_size=0.5,
                position=(0.0, 0.0, z),
            )

    @property
    def visible(self) -> bool:
        """Whether the robot is shown (in every tab)."""
        return self._visible

    @visible.setter
    def visible(self, visible: bool) -> None:
        self._visible = bool(visible)
        for frame in self._frames.values():
            frame.visible = self._visible

    def body_poses(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Body id → (position (m), wxyz) as last drawn."""
        return {b: (f.position.copy(), f.wxyz.copy()) for b, f in self._frames.items()}

    def _body_name(self, body: int) -> str:
        return self.model.body(body).name or f"body{body}"

    def update(self, q: np.ndarray) -> None:
        """Move the drawn bodies to joint positions ``q`` (rad, m)."""
        data = self._data
        data.qpos[:] = q
        mujoco.mj_kinematics(self.model, data)
        for b, frame in self._frames.items():
            frame.position = data.xpos[b]
            frame.wxyz = data.xquat[b]
