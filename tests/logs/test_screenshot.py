"""Rerun's own viewer renders a replayed run headless, and the picture shows the battlefield."""

import numpy as np
import pytest
from PIL import Image

from logs import style
from logs.reader import open_run
from logs.replay import replay, scenario_of
from logs.rerun_sink import RerunSink
from logs.rerun_tools import screenshot, vulkan_driver


def _pixels(img: np.ndarray, rgba, tol: int = 24) -> int:
    return int((np.abs(img[..., :3].astype(int) - np.array(rgba[:3])).max(axis=-1) <= tol).sum())


def test_headless_viewer_shows_uavs_nfzs_and_pa(demo_run, tmp_path, rr_env):
    if vulkan_driver() is None:
        pytest.skip("no Vulkan driver for Rerun's headless viewer: install Debian's mesa-vulkan-drivers "
                    "(apt-get install -y mesa-vulkan-drivers libvulkan1)")
    run = open_run(demo_run)
    rrd = tmp_path / "demo.rrd"
    sink = RerunSink.create("screenshot", rrd_path=rrd, cfg=scenario_of(run))
    replay(run, sink)
    sink.close()
    png = tmp_path / "shot.png"
    result = screenshot(rrd, png, rr_env)
    assert png.exists(), f"no screenshot (exit {result.returncode}):\n{result.stdout[-2000:]}"
    img = np.asarray(Image.open(png).convert("RGBA"))
    scale = img.shape[1] / 1280  # physical pixels per logical point
    counts = {name: _pixels(img, rgba) / scale**2 for name, rgba in
              (("pursuers", style.PURSUER_RGBA), ("nfz", style.NFZ_RGBA), ("pa", style.PA_RGBA))}
    assert counts["pursuers"] > 60, counts
    assert counts["nfz"] > 1500, counts
    assert counts["pa"] > 500, counts
