"""`swarm scenario show | import | export`, and the layout flowing through the commands that take --scenario."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sim import frames
from sim.config import ScenarioConfig
from swarm.cli import main

GALLERY = Path(__file__).resolve().parent.parent / "scenarios"
HOME = (-35.3632610, 149.1652300)

SITE = """speed_ratio = 1.6
[layout]
home = [-35.363261, 149.16523]
pa = {xy_m = [240.0, 260.0], radius_m = 32.0}
nfz = [{xy_m = [120.0, 380.0], radius_m = 30.0}, {xy_m = [400.0, 120.0], radius_m = 22.5}]
pursuers = [{xy_m = [240.0, 200.0], heading_deg = 45.0}, {xy_m = [300.0, 260.0]}, {xy_m = [180.0, 260.0]}]
enemy = {bearing_deg = [30.0, 60.0], distance_m = [250.0, 300.0]}
"""


def write(tmp_path, text, name="site.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_show_prints_fixed_and_drawn_parts_and_writes_a_picture(tmp_path, capsys):
    path = write(tmp_path, SITE)
    assert main(["scenario", "show", str(path), "--png", str(tmp_path / "site.png")]) == 0
    out = capsys.readouterr().out
    fixed, drawn = out.split("fixed:")[1].split("drawn at random")
    assert "PA at (240.0, 260.0) m" in fixed and "radius 32 m" in fixed
    assert "NFZ 1 at (400.0, 120.0) m" in fixed and "pursuer 0 starts at (240.0, 200.0) m" in fixed
    assert "heading 45 deg" in fixed and "heading drawn" in fixed          # pursuer 1 has none
    assert "enemy start: bearing 30-60 deg" in drawn and "team size 3..6" in drawn
    assert "NFZ(s)" not in drawn                                         # n_nfz = the two listed
    assert (tmp_path / "site.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_writes_a_plan_qgroundcontrol_opens(tmp_path, capsys):
    plan_path = tmp_path / "site.plan"
    assert main(["scenario", "export", str(write(tmp_path, SITE)), "--plan", str(plan_path)]) == 0
    plan = json.loads(plan_path.read_text())
    assert (plan["fileType"], plan["version"], plan["groundStation"]) == ("Plan", 1, "QGroundControl")
    assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2
    assert plan["mission"]["version"] == 2 and len(plan["mission"]["plannedHomePosition"]) == 3
    circles = plan["geoFence"]["circles"]
    assert [c["inclusion"] for c in circles] == [False, False] and circles[1]["circle"]["radius"] == 22.5
    (fence,) = plan["geoFence"]["polygons"]
    assert fence["inclusion"] is True and len(fence["polygon"]) == 4
    assert fence["polygon"][0] == pytest.approx(list(HOME))                     # the SW corner is home
    assert len(plan["rallyPoints"]["points"]) == 3
    east, north = frames.geodetic_to_enu(*plan["mission"]["plannedHomePosition"][:2], *HOME)
    assert (east, north) == pytest.approx((240.0, 260.0), abs=1e-6)             # the PA
    assert "enemy's start is not in the plan" in capsys.readouterr().out


def test_plan_round_trip_keeps_the_layout(tmp_path):
    src = write(tmp_path, SITE)
    plan, back = tmp_path / "site.plan", tmp_path / "back.toml"
    assert main(["scenario", "export", str(src), "--plan", str(plan)]) == 0
    assert main(["scenario", "import", str(plan), "--out", str(back), "--pa-home", "--pa-radius-m", "32"]) == 0
    a, b = ScenarioConfig.load(src), ScenarioConfig.load(back)
    assert (b.width_m, b.height_m) == pytest.approx((a.width_m, a.height_m), abs=1e-3)
    assert b.layout.home_deg == pytest.approx(a.layout.home_deg, abs=1e-9)
    assert b.layout.pa_center_m == pytest.approx(a.layout.pa_center_m, abs=0.01) and b.pa_radius_m == 32.0
    assert [c.radius_m for c in b.layout.nfz] == [c.radius_m for c in a.layout.nfz]
    for x, y in [(c.center_m, d.center_m) for c, d in zip(a.layout.nfz, b.layout.nfz)] + \
                [(s.pos_m, t.pos_m) for s, t in zip(a.layout.pursuers, b.layout.pursuers)]:
        assert np.hypot(x[0] - y[0], x[1] - y[1]) < 0.01
    assert len(b.layout.pursuers) == 3 and all(s.heading_deg is None for s in b.layout.pursuers)


def _plan(polygons=(), circles=(), rally=(), home=None) -> dict:
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "items": [], **({"plannedHomePosition": home} if home else {})},
            "geoFence": {"version": 2, "polygons": list(polygons), "circles": list(circles)},
            "rallyPoints": {"version": 2, "points": list(rally)}}


def _geo(x, y):
    lat, lon = frames.enu_to_geodetic([x, y], *HOME)
    return [float(lat), float(lon)]


def test_import_maps_fence_circles_and_rally_points(tmp_path):
    plan = _plan(circles=[{"circle": {"center": _geo(300, 300), "radius": 400}, "inclusion": True, "version": 1},
                          {"circle": {"center": _geo(150, 300), "radius": 25}, "inclusion": False, "version": 1}],
                 rally=[_geo(300, 300) + [30], _geo(300, 230) + [30]])
    path, out = write(tmp_path, json.dumps(plan), "p.plan"), tmp_path / "p.toml"
    assert main(["scenario", "import", str(path), "--out", str(out), "--pa-rally", "0"]) == 0
    cfg = ScenarioConfig.load(out)
    assert (cfg.width_m, cfg.height_m) == pytest.approx((800.0, 800.0), abs=0.05)   # the inclusion circle's box
    assert cfg.layout.pa_center_m == pytest.approx((400.0, 400.0), abs=0.05)        # rally 0, in the new frame
    assert len(cfg.layout.pursuers) == 1 and cfg.layout.pursuers[0].pos_m == pytest.approx((400.0, 330.0), abs=0.05)
    assert len(cfg.layout.nfz) == 1 and cfg.layout.nfz[0].radius_m == 25.0
    assert "latlon_deg" in out.read_text()                                          # written geodetic


@pytest.mark.parametrize("plan, flags, message", [
    (_plan(polygons=[{"inclusion": False, "polygon": [_geo(0, 0), _geo(50, 0), _geo(0, 50)], "version": 1}]),
     ["--pa-lat", "-35.362", "--pa-lon", "149.167"], "geoFence.polygons[0] is an exclusion polygon"),
    (_plan(rally=[_geo(100, 100)]), ["--pa-rally", "3"], "--pa-rally 3: p.plan has 1 rally point(s)"),
    (_plan(rally=[_geo(100, 100)]), ["--pa-home"], "--pa-home: p.plan has no mission.plannedHomePosition"),
    ({"fileType": "Mission"}, [], "not a QGroundControl plan"),
    (_plan(circles=[{"circle": {"center": _geo(250, 250), "radius": 40}, "inclusion": False, "version": 1}],
           home=_geo(250, 250) + [0]), ["--pa-home"], "layout.nfz[0]"),                  # an NFZ over the PA
])
def test_import_refuses_what_the_world_cannot_hold(tmp_path, capsys, plan, flags, message):
    path = write(tmp_path, json.dumps(plan), "p.plan")
    assert main(["scenario", "import", str(path), "--out", str(tmp_path / "p.toml"), *flags]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "p.toml").exists()


# -- the layout through the commands ----------------------------------------------------------------------------------
def test_a_flag_that_breaks_the_layout_is_one_line_error(tmp_path, capsys):
    path = write(tmp_path, SITE)
    assert main(["eval", "--scenario", str(path), "--nfz", "1", "--episodes", "1", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "--nfz 1" in err and "layout.nfz lists 2 NFZs but n_nfz = 1" in err and len(err.strip().splitlines()) == 1


def test_eval_flies_the_layout(tmp_path, capsys):
    path = write(tmp_path, SITE)
    assert main(["eval", "--scenario", str(path), "--pursuers", "scripted", "--episodes", "3", "--json",
                 "--no-log"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["config"]["layout"]["pa"] == {"xy_m": [240.0, 260.0], "radius_m": 32.0}
    assert report["config"]["pa_radius_m"] == 32.0 and report["config"]["n_nfz"] == 2


def test_train_and_experiment_take_the_scenario_file(tmp_path):
    from swarm.cli import build_parser
    from swarm.commands import experiment, train

    path = write(tmp_path, SITE)
    args = build_parser().parse_args(["train", "--scenario", str(path), "--out", str(tmp_path / "run")])
    scenario = train.build_config(args).scenario_config()
    assert scenario.layout == ScenarioConfig.load(path).layout and scenario.speed_ratio == 1.6
    args = build_parser().parse_args(["experiment", "paper", "--reduced", "--scenario", str(path)])
    exp = experiment.build_config(args)
    from policies.config import TrainConfig
    assert TrainConfig.from_dict(exp.train).scenario_config().layout == ScenarioConfig.load(path).layout


def test_sitl_serves_at_the_layouts_home():
    from swarm.common import sitl_origin

    cfg = ScenarioConfig.load(GALLERY / "geodetic_site.toml")
    origin = sitl_origin(cfg)
    assert (origin.lat_deg, origin.lon_deg) == cfg.layout.home_deg
    assert sitl_origin(ScenarioConfig()).lat_deg == pytest.approx(HOME[0])


@pytest.mark.parametrize("path", sorted(GALLERY.glob("*.toml")), ids=lambda p: p.stem)
def test_every_gallery_scenario_loads_and_says_what_it_tests(path):
    cfg = ScenarioConfig.load(path)
    assert cfg.layout is not None and not cfg.layout.empty
    assert path.read_text().startswith("# ")                   # a comment on what it tests


def test_the_gallery_geodetic_scenario_is_its_plan_imported(tmp_path):
    out = tmp_path / "again.toml"
    assert main(["scenario", "import", str(GALLERY / "geodetic_site.plan"), "--out", str(out), "--pa-home",
                 "--pa-radius-m", "30"]) == 0
    assert tomllib.loads(out.read_text()) == tomllib.loads((GALLERY / "geodetic_site.toml").read_text())
