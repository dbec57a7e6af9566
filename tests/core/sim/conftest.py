"""The humanoid model shared by the simulation tests."""

import pytest

from core.sim import load_humanoid


@pytest.fixture(scope="module")
def model():
    return load_humanoid()
