"""Shared fixtures: paths of the real data shipped with the project."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, before mujoco is imported

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # bench/ (the suite's generators) is not installed
    sys.path.insert(0, str(ROOT))
DATA = ROOT / "tests" / "data"
DEMO = ROOT / "sessions" / "demo"


@pytest.fixture(scope="session")
def asf_path() -> Path:
    return DEMO / "86.asf"


@pytest.fixture(scope="session")
def amc_01() -> Path:
    return DEMO / "86_01.amc"


@pytest.fixture(scope="session")
def amc_09() -> Path:
    return DATA / "cmu86" / "86_09.amc"


@pytest.fixture(scope="session")
def labels_path() -> Path:
    return DATA / "cmu86" / "labels.json"


@pytest.fixture(scope="session")
def bvh_files() -> list[Path]:
    return sorted((DATA / "bvh").glob("*.bvh"))


@pytest.fixture(scope="session")
def motion_01(amc_01):
    from core.io import load_motion

    return load_motion(amc_01)


@pytest.fixture(scope="session")
def motion_09(amc_09, asf_path):
    from core.io import load_motion

    return load_motion(amc_09, asf=asf_path)


@pytest.fixture(scope="session")
def tiny_session(tmp_path_factory, amc_01):
    """4 frames of 86_01 with the arms away from the body, 6 cameras of 160x120."""
    pytest.importorskip("mujoco")
    from core.capture.synth import make_session
    from core.io import load_motion
    from core.motion import Motion

    m = load_motion(amc_01)
    sub = Motion(m.values[[600, 640, 680, 720]], m.channels, 10.0, m.skeleton)
    out = tmp_path_factory.mktemp("capture") / "s"
    make_session(sub, out, cameras=6, size=(160, 120))
    return out
