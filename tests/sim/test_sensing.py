import math

import numpy as np
import pytest

from sim.config import ScenarioConfig
from sim.geometry import geometry
from sim.sensing import comms_neighbours, radar
from sim.world import build_world

CFG = ScenarioConfig(n_nfz=0)


def _world(others, evader=(450.0, 450.0), nfz_c=(), nfz_r=(), cfg=CFG):
    """Pursuer 0 at (200, 200) facing east; `others` are more pursuers (all facing east)."""
    pos = [[200.0, 200.0]] + [list(p) for p in others]
    return build_world(cfg, pos, 2.0, 0.0, evader, 2.0, 0.0, [250.0, 50.0], nfz_center_m=nfz_c, nfz_radius_m=nfz_r)


def _at(dist, bearing_deg):
    return (200.0 + dist * math.cos(math.radians(bearing_deg)), 200.0 + dist * math.sin(math.radians(bearing_deg)))


def _tracks(world, cfg=CFG):
    return radar(world, geometry(world), cfg)


def test_fan_edges():
    w = _world([_at(50, 59.0), _at(50, -61.0), _at(60, 179.0)])
    t = _tracks(w)
    assert t.valid[0, 0].sum() == 1
    assert t.dist_m[0, 0, 0] == pytest.approx(50.0)
    # beta = alpha - phi: an object 59 deg to the left has beta = -59 deg
    assert math.degrees(t.bearing_rad[0, 0, 0]) == pytest.approx(-59.0)


def test_range_limit():
    w = _world([_at(99.0, 10.0), _at(101.0, -10.0)])
    t = _tracks(w)
    assert t.valid[0, 0].tolist() == [True, False, False, False, False]
    assert t.dist_m[0, 0, 0] == pytest.approx(99.0)


def test_five_nearest_cut_and_order():
    w = _world([_at(d, b) for d, b in [(80, 5), (20, -40), (60, 30), (40, 0), (30, 20)]], evader=_at(70, -10))
    t = _tracks(w)
    assert t.valid[0, 0].all()
    np.testing.assert_allclose(t.dist_m[0, 0], [20, 30, 40, 60, 70])  # 80 m is the sixth: cut


def test_zero_padding():
    w = _world([_at(30, 0), _at(50, 10)])
    t = _tracks(w)
    assert t.valid[0, 0].tolist() == [True, True, False, False, False]
    assert np.all(t.dist_m[0, 0, 2:] == 0) and np.all(t.bearing_rad[0, 0, 2:] == 0)


def test_nfz_seen_at_its_edge():
    cfg = ScenarioConfig(n_nfz=1)
    w = _world([], nfz_c=[[250.0, 200.0]], nfz_r=[20.0], cfg=cfg)
    t = _tracks(w, cfg)
    assert t.valid[0, 0, 0] and t.is_nfz[0, 0, 0]
    assert t.dist_m[0, 0, 0] == pytest.approx(30.0)
    assert t.bearing_rad[0, 0, 0] == pytest.approx(0.0)


def test_dead_uavs_are_not_seen():
    w = _world([_at(30, 0)])
    w = w.replace(alive=w.alive & np.array([[True, False, False, False, False, False, True]]))
    assert not _tracks(w).valid[0, 0].any()


def test_comms_neighbours_range_and_count():
    cfg = ScenarioConfig(n_nfz=0, comm_max_neighbours=2)
    w = _world([_at(100, 90), _at(149, 180), _at(151, 0), _at(50, 270)], cfg=cfg)
    nbr, ok = comms_neighbours(w, geometry(w), cfg)
    got = sorted(int(j) for j, v in zip(nbr[0, 0], ok[0, 0]) if v)
    assert got == [1, 4]  # the two nearest within 150 m (149 m is third, 151 m out of range)
