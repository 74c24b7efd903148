import pytest
import torch


@pytest.fixture(autouse=True)
def _seeded_torch():
    """Tests that draw from torch's global generator draw the same numbers every run."""
    torch.manual_seed(0)
    yield
