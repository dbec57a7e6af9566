"""Motion: channel values over time at a frame rate, with an optional skeleton."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from core.errors import DataError
from core.skeleton import TRANSLATION_DOFS, Skeleton

__all__ = ["Motion", "continuous_angles", "is_translation"]


def is_translation(channel: str) -> bool:
    """True for ``*.tx``, ``*.ty``, ``*.tz`` channels (metres); every other is an angle."""
    return channel.rsplit(".", 1)[-1] in TRANSLATION_DOFS


def continuous_angles(values: npt.ArrayLike, *, spread: float = 0.5 * np.pi,
                      share: float = 0.9) -> npt.NDArray[np.float64]:
    """(T, D) angle channels [rad] made continuous over time without glitch-borne offsets.

    ``np.unwrap`` alone follows every jump of more than pi: one glitched frame (a capture
    that flips a bone for a frame) leaves the rest of the channel 2 pi away from where it
    was, the same rotation but far off as a feature. A channel that stays near its circular
    mean (``share`` of its frames within ``spread`` of it, as a joint angle does) is written
    as that mean plus the wrapped difference, which glitches cannot offset; a channel that
    goes round (a heading, a spin) is unwrapped.

    Args:
        values: (T, D) angles in radians, frames along axis 0.
    """
    x = np.array(values, dtype=np.float64)
    if x.ndim != 2 or len(x) == 0:
        return x
    mean = np.angle(np.exp(1j * x).mean(axis=0))  # (D,) circular mean
    diff = np.angle(np.exp(1j * (x - mean)))  # (T, D) in (-pi, pi]
    near = (np.abs(diff) <= spread).mean(axis=0) >= share
    out = np.unwrap(x, axis=0)
    out[:, near] = (mean + diff)[:, near]  # centred in (-pi, pi], glitches or not
    return out


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion as channels over time. Immutable: operations return new motions."""

    values: npt.NDArray[np.float64]
    """(T, D) float64 channel values; rotations in radians, translations in metres."""
    channels: tuple[str, ...]
    """The D channel names, ``"<joint>.<dof>"`` when there is a skeleton."""
    fps: float
    """Frame rate in [Hz]."""
    skeleton: Skeleton | None = None
    """The joint tree the channels drive, when known."""

    def __post_init__(self) -> None:
        vals = np.array(self.values, dtype=np.float64)
        if vals.ndim == 1 and len(self.channels) == 1:
            vals = vals[:, None]
        if vals.ndim != 2:
            raise DataError(f"Motion values must be a (T, D) array; got shape {vals.shape}.")
        chans = tuple(str(c) for c in self.channels)
        if vals.shape[1] != len(chans):
            raise DataError(f"Motion has {vals.shape[1]} value columns but {len(chans)} "
                            "channel names.")
        if len(set(chans)) != len(chans):
            dup = sorted(c for c, k in Counter(chans).items() if k > 1)
            raise DataError(f"Motion channel names must be unique; repeated: {dup}.")
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise DataError(f"Motion fps must be a positive number; got {self.fps!r}.")
        vals.setflags(write=False)
        object.__setattr__(self, "values", vals)
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "fps", fps)

    # -- facts -----------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.values.shape[1])

    @property
    def duration(self) -> float:
        """Length in [s], from the first frame's start to the last frame's end."""
        return self.n_frames / self.fps

    @property
    def joints(self) -> tuple[str, ...]:
        """Joint names of the skeleton, or the channel prefixes when there is none."""
        if self.skeleton is not None:
            return self.skeleton.names
        seen: dict[str, None] = {}
        for c in self.channels:
            seen.setdefault(c.rsplit(".", 1)[0], None)
        return tuple(seen)

    def _columns(self) -> dict[str, int]:
        # Built on first use and kept: a search of ``channels`` per lookup makes selecting
        # D channels quadratic in D.
        col = self.__dict__.get("_col")
        if col is None:
            col = {c: i for i, c in enumerate(self.channels)}
            object.__setattr__(self, "_col", col)
        return col

    def index(self, channel: str) -> int:
        try:
            i = self._columns().get(channel)
        except TypeError:  # an unhashable name is no channel's name either
            i = None
        if i is None:
            raise DataError(f"Channel {channel!r} not in motion. Available: "
                            f"{list(self.channels)}")
        return i

    def rotation_mask(self) -> npt.NDArray[np.bool_]:
        """(D,) bool, True for angle channels."""
        return np.array([not is_translation(c) for c in self.channels], dtype=bool)

    # -- operations ------------------------------------------------------------------------
    def _replace(self, values: npt.ArrayLike, channels: Sequence[str] | None = None,
                 fps: float | None = None) -> Motion:
        return Motion(np.asarray(values, dtype=np.float64),
                      self.channels if channels is None else tuple(channels),
                      self.fps if fps is None else fps, self.skeleton)

    def frames(self, start: int | None = None, stop: int | None = None) -> Motion:
        """Frames ``start`` (inclusive) to ``stop`` (exclusive), Python slice rules."""
        return self._replace(self.values[start:stop])

    def select(self, channels: Iterable[str]) -> Motion:
        """Only the named channels, in the given order."""
        names = list(channels)
        idx = [self.index(c) for c in names]
        return self._replace(self.values[:, idx], names)

    def positions(self) -> npt.NDArray[np.float64]:
        """(T, J, 3) float64 world joint positions in metres (needs a skeleton)."""
        if self.skeleton is None:
            raise DataError("This motion has no skeleton, so it has no joint positions; "
                            "load it from ASF/AMC or BVH, or give a skeleton.")
        ret: npt.NDArray[np.float64] = self.skeleton.forward_kinematics(self.values, self.channels)
        return ret

    def resample(self, *, fps: float | None = None, n_frames: int | None = None) -> Motion:
        """Cubic-spline resampling to a new rate (same duration) or to exactly ``n_frames``.

        Angles are unwrapped first so a turn through +-pi does not swing the long way round.
        With ``n_frames`` the first and last frames are kept and the rate becomes
        ``(n_frames - 1) / ((T - 1) / fps)``.
        """
        if (fps is None) == (n_frames is None):
            raise DataError("Give exactly one of fps or n_frames to resample.")
        n = self.n_frames
        if n < 2:
            raise DataError(f"Resampling needs at least 2 frames; this motion has {n}.")
        t_old = np.arange(n) / self.fps
        if fps is not None:
            if not (np.isfinite(fps) and fps > 0):
                raise DataError(f"fps must be positive; got {fps!r}.")
            count = int(np.floor(t_old[-1] * fps + 1e-9)) + 1
            t_new = np.arange(count) / fps
            new_fps = float(fps)
        else:
            assert n_frames is not None  # exactly one of the two, checked above
            if int(n_frames) < 2:
                raise DataError(f"n_frames must be at least 2; got {n_frames!r}.")
            t_new = np.linspace(0.0, t_old[-1], int(n_frames))
            new_fps = (int(n_frames) - 1) / t_old[-1]
        vals = self.values.copy()
        rot = self.rotation_mask()
        vals[:, rot] = np.unwrap(vals[:, rot], axis=0)
        out = CubicSpline(t_old, vals, axis=0)(t_new) if n >= 3 else \
            vals[0] + (vals[1] - vals[0]) * (t_new / t_old[-1])[:, None]
        return self._replace(out, fps=new_fps)

    @staticmethod
    def concatenate(motions: Sequence[Motion]) -> Motion:
        """Motions one after another; they must share channels and frame rate."""
        if not motions:
            raise DataError("concatenate needs at least one motion.")
        first = motions[0]
        for i, m in enumerate(motions[1:], start=1):
            if m.channels != first.channels:
                raise DataError(f"Motion {i} has different channels from motion 0; "
                                "select the same channels before concatenating.")
            if abs(m.fps - first.fps) > 1e-9:
                raise DataError(f"Motion {i} runs at {m.fps:g} fps, motion 0 at "
                                f"{first.fps:g} fps; resample first.")
        return first._replace(np.concatenate([m.values for m in motions], axis=0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Motion):
            return NotImplemented
        return (self.channels == other.channels and self.fps == other.fps
                and np.array_equal(self.values, other.values)
                and self.skeleton == other.skeleton)

    __hash__ = None  # type: ignore[assignment]
