"""The capture of a multi-camera session: voxels, skeleton curve, the fitted common model,
and the frame's Da Vinci posture, with a frame slider and a play button."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.viewer.markup import text
from app.viewer.state import ClientState
from core.capture.record import CaptureRecord

if TYPE_CHECKING:
    import viser

__all__ = ["CaptureHandles", "populate_capture_tab", "draw_capture_frame", "CAPTURE_OFFSET",
           "DAVINCI_OFFSET", "DAVINCI_SIZE"]

CAPTURE_OFFSET = np.array([3.0, 0.0, 0.0])
"""Where the captured volume stands (its mean ground position), viewer metres."""
DAVINCI_OFFSET = np.array([5.0, 0.0, 1.0])
"""Centre of the Da Vinci posture."""
DAVINCI_SIZE = 1.8
"""The Da Vinci posture is scaled to fit a cube this wide (metres)."""


@dataclass(frozen=True, eq=False)
class CaptureHandles:
    """The capture folder's controls."""

    folder: viser.GuiFolderHandle
    info: viser.GuiMarkdownHandle
    play: viser.GuiCheckboxHandle
    frame: viser.GuiSliderHandle[int]
    status: viser.GuiMarkdownHandle
    """The frame shown and its capture status."""


def populate_capture_tab(state: ClientState, record: CaptureRecord,
                         act: Callable[[str, ClientState, dict[str, Any]], None]
                         ) -> CaptureHandles:
    """The capture folder for a session that has a capture record."""
    gui = state.client.gui
    bad = sum(s != "ok" for s in record.status)
    with gui.add_folder("Capture") as folder:
        g = CaptureHandles(
            folder=folder,
            info=gui.add_markdown(
                f"{record.n_frames} frames captured, {bad} reported and interpolated; common "
                f"model of {len(record.joint_names)} joints."),
            play=gui.add_checkbox("Play capture", initial_value=True),
            frame=gui.add_slider("Capture frame", min=0, max=max(1, record.n_frames - 1),
                                 step=1, initial_value=0),
            status=gui.add_markdown(""))
    # Only a person's moves seek: the player moves the slider itself, without a client.
    g.frame.on_update(lambda e: e.client is not None and act(
        "capture_seek", state, {"frame": g.frame.value}))
    state.update(capture=g)
    return g


def _placement(record: CaptureRecord) -> npt.NDArray[np.float64]:
    """(3,) shift that stands the capture at CAPTURE_OFFSET (its mean ground position)."""
    centre = np.nanmean(record.joints[:, 0], axis=0) if record.joints.size else np.zeros(3)
    centre = np.nan_to_num(centre)
    centre[2] = 0.0
    return CAPTURE_OFFSET - centre


def draw_capture_frame(state: ClientState, record: CaptureRecord, t: int) -> None:
    """Draw row ``t``: voxels (grey), skeleton curve (orange), common model (blue), Da Vinci
    posture (beside it)."""
    scene = state.client.scene
    f = record.frame(t)
    shift = _placement(record)
    if len(f["points"]):
        scene.add_point_cloud("/capture/voxels", points=(f["points"] + shift).astype(np.float32),
                              colors=(170, 170, 180), point_size=0.012)
    else:
        scene.remove_by_name("/capture/voxels")
    if len(f["edges"]):
        seg = np.stack([f["nodes"][f["edges"][:, 0]], f["nodes"][f["edges"][:, 1]]], axis=1)
        scene.add_line_segments("/capture/curve", points=(seg + shift).astype(np.float32),
                                colors=(255, 140, 0), thickness=0.015)
    else:
        scene.remove_by_name("/capture/curve")
    joints = f["joints"] + shift
    bones = [(p, j) for j, p in enumerate(record.parents) if p >= 0]
    if bones and np.isfinite(joints).all():
        seg = np.stack([joints[[p for p, _ in bones]], joints[[j for _, j in bones]]], axis=1)
        scene.add_line_segments("/capture/model", points=seg.astype(np.float32),
                                colors=(40, 110, 230), thickness=0.025)
        scene.add_point_cloud("/capture/joints", points=joints.astype(np.float32),
                              colors=(20, 60, 200), point_size=0.04)
    dav = f["davinci"]
    ok = np.isfinite(dav).all(axis=1)
    if ok.any():
        d = dav[ok] - dav[ok].mean(axis=0)
        d = d * (DAVINCI_SIZE / max(float(np.ptp(d, axis=0).max()), 1e-9))
        scene.add_point_cloud("/capture/davinci", points=(d + DAVINCI_OFFSET).astype(np.float32),
                              colors=(120, 180, 120), point_size=0.012)
    else:
        scene.remove_by_name("/capture/davinci")
    status = record.status[t]
    if state.capture is not None:
        state.capture.status.content = (
            f"Frame {int(record.frames[t])}: "
            + ("ok" if status == "ok" else f"**{text(status)}**"))
