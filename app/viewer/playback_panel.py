"""A segment played as a stick figure (forward kinematics of the session's skeleton)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from app.viewer.state import FIGURE_OFFSET, ClientState
from core.motion import Motion

__all__ = ["figure_frames", "draw_figure", "bones"]


def bones(motion: Motion) -> npt.NDArray[np.int64]:
    """(B, 2) parent, child joint indices of the skeleton's bones."""
    sk = motion.skeleton
    return np.array([(p, j) for j, p in enumerate(sk.parents) if p >= 0], dtype=np.int64)


def figure_frames(positions: npt.NDArray[np.float64], start: int, stop: int
                  ) -> npt.NDArray[np.float64]:
    """(F, J, 3) joint positions of frames [start, stop), viewer frame (z up), metres.

    Motion files are y-up; the viewer is z-up. The figure stands at FIGURE_OFFSET with its
    root over it at the segment's first frame, so it does not walk out of view.
    """
    p = positions[start:stop][:, :, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])  # y-up -> z-up
    root = p[0, 0].copy()
    root[2] = 0.0
    return p - root + FIGURE_OFFSET


def draw_figure(state: ClientState, frame: npt.NDArray[np.float64],
                bone_index: npt.NDArray[np.int64], colour: tuple[int, int, int],
                name: str = "/figure/bones") -> None:
    """Bones of one frame as line segments, under ``name``."""
    seg = np.stack([frame[bone_index[:, 0]], frame[bone_index[:, 1]]], axis=1)
    state.client.scene.add_line_segments(name, points=seg.astype(np.float32),
                                         colors=colour, thickness=0.025)
