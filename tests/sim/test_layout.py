"""Fixed layouts (`[layout]` in a scenario file): parsing, validation, geodetic positions, and the random stream."""

import hashlib
import tomllib

import numpy as np
import pytest

from sim import frames
from sim.config import ConfigError, ScenarioConfig
from sim.evaluate import episode_worlds
from sim.layout import Layout
from sim.scenario import sample_worlds

HOME = (-35.363261, 149.165230)

SITE = """
[layout]
home = [-35.363261, 149.165230]
[layout.pa]
xy_m = [250.0, 250.0]
radius_m = 35
[[layout.nfz]]
xy_m = [200.0, 330.0]
radius_m = 30
[[layout.nfz]]
xy_m = [330.0, 150.0]
radius_m = 25
[[layout.pursuers]]
xy_m = [250.0, 190.0]
heading_deg = 90
[[layout.pursuers]]
xy_m = [310.0, 250.0]
"""


def cfg_of(text: str) -> ScenarioConfig:
    return ScenarioConfig.from_dict(tomllib.loads(text), where="test.toml")


def digest(world) -> str:
    h = hashlib.sha256()
    for name in world.__dataclass_fields__:
        h.update(name.encode())
        h.update(np.ascontiguousarray(getattr(world, name)).tobytes())
    return h.hexdigest()[:16]


# -- the stream without a layout --------------------------------------------------------------------------------
def portable_digest(world) -> str:
    """`digest` of the world with its floats rounded to 1e-9 (m, m/s, rad): numpy's float64 sin / cos / arctan2 differ
    in the last bit between CPUs (SIMD code with AVX-512, the C library without), and so do exact digests."""
    h = hashlib.sha256()
    for name in world.__dataclass_fields__:
        a = np.ascontiguousarray(getattr(world, name))
        if a.dtype.kind == "f":
            a = np.round(a, 9) + 0.0                  # + 0.0: -0.0 and 0.0 hash alike
        h.update(name.encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


# Portable digests of sample_worlds / episode_worlds. The draws are those of the code before layouts existed (commit
# 98596d1), whose exact digests this test held until 2026-12-25 (they passed on AVX-512 machines; an AVX2 one gives
# other last bits). Recorded results and the seeded tests depend on these draws. Nudging every sin, cos, arctan2 and
# hypot of the draw by one ulp either way changes every exact digest and none of these.
BEFORE_LAYOUTS = {
    (False, 0): "2b542545157244c3", (False, 1): "657c0de99b23944a", (False, 1000): "afc6953f5cbf6b78",
    (False, "ep"): "bf466538f2b163eb",
    (True, 0): "aa478bfdb5da84cc", (True, 1): "5d1b88a78c36e456", (True, 1000): "045de8a1edf3c6b9",
    (True, "ep"): "b12968b2ce6474ba",
}


@pytest.mark.parametrize("crowded", [False, True])
def test_no_layout_draws_exactly_what_it_drew_before_layouts(crowded):
    cfg = ScenarioConfig(n_nfz=10, n_pursuers_max=8) if crowded else ScenarioConfig()
    for seed in (0, 1, 1000):
        assert portable_digest(sample_worlds(cfg, np.random.default_rng(seed), 64)) == BEFORE_LAYOUTS[crowded, seed]
    assert portable_digest(episode_worlds(cfg, 1000, 0, 20)) == BEFORE_LAYOUTS[crowded, "ep"]


def test_an_empty_layout_draws_the_same_worlds_as_none():
    plain, empty = ScenarioConfig(), cfg_of("[layout]\n")
    assert empty.layout == Layout() and plain.layout is None
    for seed in range(5):
        assert digest(sample_worlds(empty, np.random.default_rng(seed), 32)) == \
            digest(sample_worlds(plain, np.random.default_rng(seed), 32))


def test_no_layout_keeps_to_dict_as_it_was():
    assert "layout" not in ScenarioConfig().to_dict()
    assert cfg_of(SITE).to_dict()["layout"]["pa"] == {"xy_m": [250.0, 250.0], "radius_m": 35.0}


# -- fixed parts fixed, random parts random -------------------------------------------------------------------------
def test_fixed_parts_repeat_over_episodes_and_the_rest_changes():
    cfg = cfg_of(SITE)
    w = episode_worlds(cfg, 1000, 0, 50)
    assert np.all(w.pa_center_m == [250.0, 250.0]) and np.all(w.pa_radius_m == 35.0)
    assert cfg.n_nfz == 2 and w.nfz_present.all()
    assert np.all(w.nfz_center_m == [[200.0, 330.0], [330.0, 150.0]]) and np.all(w.nfz_radius_m == [30.0, 25.0])
    assert np.all(w.pos_m[:, 0] == [250.0, 190.0]) and np.allclose(w.heading_rad[:, 0], np.pi / 2)
    assert np.all(w.pos_m[:, 1] == [310.0, 250.0])
    assert len(np.unique(w.heading_rad[:, 1])) > 40          # no heading given: drawn
    assert len(np.unique(w.pos_m[:, -1, 0])) > 40             # the enemy: drawn
    assert len(np.unique(w.n_pursuers)) > 1                    # the team size: drawn
    again = episode_worlds(cfg, 1000, 0, 50)
    assert digest(again) == digest(w)                          # the same seed, the same episodes


def test_random_parts_keep_clear_of_fixed_nfzs():
    cfg = cfg_of(SITE + "\n").replace(n_nfz=8)                 # 2 fixed, 6 drawn around them
    w = sample_worlds(cfg, np.random.default_rng(3), 400)
    fixed_c, fixed_r = np.array([[200.0, 330.0], [330.0, 150.0]]), np.array([30.0, 25.0])
    for k in range(2):
        d = np.linalg.norm(w.pos_m - fixed_c[k], axis=-1)
        assert np.all((d >= fixed_r[k] + cfg.spawn_clearance_m) | ~w.present)
    drawn = w.nfz_present[:, 2:]
    assert drawn.mean() > 0.9
    for k in range(2):
        gap = np.linalg.norm(w.nfz_center_m[:, 2:] - fixed_c[k], axis=-1) - w.nfz_radius_m[:, 2:] - fixed_r[k]
        assert np.all((gap >= 0) | ~drawn)


def test_the_team_size_is_drawn_from_the_same_stream_with_or_without_a_layout():
    """A layout that fixes the site keeps the layout-free draws: episode i has the same team size."""
    assert np.array_equal(episode_worlds(cfg_of(SITE), 5, 0, 40).n_pursuers,
                          episode_worlds(ScenarioConfig(), 5, 0, 40).n_pursuers)


def test_enemy_point_and_sector():
    point = cfg_of(SITE + "[layout.enemy]\nxy_m = [480.0, 20.0]\n")
    w = episode_worlds(point, 0, 0, 10)
    assert np.all(w.pos_m[:, -1] == [480.0, 20.0])
    assert np.allclose(w.heading_rad[:, -1], np.arctan2(250.0 - 20.0, 250.0 - 480.0))   # at the PA
    sector = cfg_of(SITE + "[layout.enemy]\nbearing_deg = [30, 60]\ndistance_m = [200, 240]\n")
    e = episode_worlds(sector, 0, 0, 200).pos_m[:, -1] - [250.0, 250.0]
    bearing, dist = np.degrees(np.arctan2(e[:, 1], e[:, 0])), np.linalg.norm(e, axis=-1)
    assert np.all((bearing >= 30 - 1e-9) & (bearing <= 60 + 1e-9)) and np.all((dist >= 200) & (dist <= 240))
    assert bearing.std() > 5 and dist.std() > 5


# -- geodetic positions ---------------------------------------------------------------------------------------------
def test_a_known_latlon_lands_within_a_tenth_of_a_metre_of_its_enu_point():
    east, north = 123.4, 321.0
    lat, lon = frames.enu_to_geodetic([east, north], *HOME)
    cfg = cfg_of(f"[layout]\nhome = {list(HOME)}\n[layout.pa]\nlatlon_deg = [{float(lat)!r}, {float(lon)!r}]\n")
    assert np.hypot(cfg.layout.pa_center_m[0] - east, cfg.layout.pa_center_m[1] - north) < 0.1
    # and an independent check of the plane: 0.001 deg of latitude is about 111.3 m north at any longitude
    cfg2 = cfg_of(f"[layout]\nhome = {list(HOME)}\n[layout.pa]\nlatlon_deg = [{HOME[0] + 0.001!r}, {HOME[1]!r}]\n")
    assert cfg2.layout.pa_center_m[0] == pytest.approx(0.0, abs=1e-9)
    assert cfg2.layout.pa_center_m[1] == pytest.approx(111.32, abs=0.1)


def test_latlon_needs_home():
    with pytest.raises(ConfigError, match=r"layout.pa.latlon_deg.*needs layout.home"):
        cfg_of("[layout.pa]\nlatlon_deg = [-35.36, 149.16]\n")


# -- validation: each error names the item and its values -------------------------------------------------------------
@pytest.mark.parametrize("text, pattern", [
    ("[layout.pa]\nxy_m = [250.0, 250.0]\n[[layout.nfz]]\nxy_m = [270.0, 250.0]\nradius_m = 20\n",
     r"layout.nfz\[0\] at \(270.0, 250.0\) m \(radius 20 m\) overlaps the PA at \(250.0, 250.0\) m \(radius 30 m\)"),
    ("[[layout.nfz]]\nxy_m = [100.0, 100.0]\nradius_m = 20\n[[layout.nfz]]\nxy_m = [400.0, 400.0]\nradius_m = 20\n"
     "[[layout.pursuers]]\nxy_m = [10.0, 10.0]\n[[layout.pursuers]]\nxy_m = [405.0, 395.0]\n",
     r"layout.pursuers\[1\] at \(405.0, 395.0\) m is inside layout.nfz\[1\] at \(400.0, 400.0\) m \(radius 20 m"),
    ("[[layout.pursuers]]\nxy_m = [100.0, 100.0]\n[[layout.pursuers]]\nxy_m = [520.0, 100.0]\n",
     r"layout.pursuers\[1\] at \(520.0, 100.0\) m is outside the 500 x 500 m battlefield"),
    ("[layout.enemy]\nxy_m = [-5.0, 100.0]\n", r"layout.enemy at \(-5.0, 100.0\) m is outside"),
    ("n_pursuers_max = 2\nn_pursuers_min = 2\n[layout]\npursuers = [{xy_m = [100.0, 100.0]}, "
     "{xy_m = [150.0, 100.0]}, {xy_m = [200.0, 100.0]}]\n",
     r"layout.pursuers lists 3 starts but n_pursuers_max = 2"),
    ("[layout.pa]\nxy_m = [250.0, 250.0]\nradius = 30\n", r"layout.pa: unknown key\(s\) radius"),
    ("[layout]\nsite = 1\n", r"layout: unknown key\(s\) site"),
    ("[[layout.nfz]]\nxy_m = [100.0, 100.0]\nradius_m = 20\n[[layout.nfz]]\nxy_m = [300.0, 100.0]\nr = 5\n",
     r"layout.nfz\[1\]: unknown key\(s\) r"),
    ("n_nfz = 1\n[layout]\nnfz = [{xy_m = [100.0, 100.0], radius_m = 20}, {xy_m = [300.0, 100.0], radius_m = 20}]\n",
     r"layout.nfz lists 2 NFZs but n_nfz = 1"),
    ("[[layout.nfz]]\nxy_m = [100.0, 100.0]\n", r"layout.nfz\[0\]: radius_m is missing"),
    ("[layout.pa]\nxy_m = [250.0]\n", r"layout.pa.xy_m = \[250.0\]: expected two numbers"),
    ("[layout.pa]\nxy_m = [250.0, 250.0]\n[layout.enemy]\nxy_m = [260.0, 250.0]\n", r"layout.enemy .* inside the PA"),
    ("[layout.pa]\nxy_m = [250.0, 250.0]\n[layout.enemy]\nbearing_deg = [0, 90]\ndistance_m = [600, 700]\n",
     r"layout.enemy sector \(bearing_deg \[0.0, 90.0\], distance_m \[600.0, 700.0\]\).* wholly outside"),
    ("[layout.enemy]\nbearing_deg = [90, 0]\ndistance_m = [300, 400]\n", r"layout.enemy.bearing_deg = \[90.0, 0.0\]"),
    ("[layout.enemy]\nxy_m = [1.0, 1.0]\nbearing_deg = [0, 90]\n", r"layout.enemy: give a point .* not both"),
    ("[[layout.pursuers]]\nxy_m = [100.0, 100.0]\n[[layout.pursuers]]\nxy_m = [101.0, 100.0]\n",
     r"layout.pursuers\[0\] at \(100.0, 100.0\) m and layout.pursuers\[1\] .* within danger_dist_m"),
])
def test_a_layout_that_cannot_be_flown_is_refused_naming_the_item(text, pattern):
    with pytest.raises(ConfigError, match=pattern) as err:
        cfg_of(text)
    assert str(err.value).startswith("test.toml: ")


def test_a_flag_that_breaks_the_layout_is_refused_too():
    cfg = cfg_of(SITE)
    with pytest.raises(ConfigError, match=r"layout.nfz lists 2 NFZs but n_nfz = 0"):
        cfg.replace(n_nfz=0)
    with pytest.raises(ConfigError, match=r"layout.pursuers lists 2 starts but n_pursuers_max = 1"):
        cfg.replace(n_pursuers_min=1, n_pursuers_max=1)


def test_load_reads_a_layout_from_a_file_and_to_toml_writes_it_back(tmp_path):
    path = tmp_path / "site.toml"
    path.write_text("speed_ratio = 2.0\n" + SITE)
    cfg = ScenarioConfig.load(path)
    assert cfg.speed_ratio == 2.0 and cfg.layout.pursuers[0].heading_deg == 90.0
    again = tmp_path / "again.toml"
    again.write_text(cfg.to_toml())
    assert ScenarioConfig.load(again) == cfg
