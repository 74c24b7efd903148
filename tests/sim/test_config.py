import math

import pytest

from sim.config import ConfigError, ScenarioConfig


def test_defaults_follow_the_paper_and_the_issue():
    cfg = ScenarioConfig()
    assert (cfg.width_m, cfg.height_m) == (500.0, 500.0)
    assert cfg.evader_speed_max_m_s == pytest.approx(3.5)
    assert cfg.heading_rate_max_rad_s == pytest.approx(math.pi / 6)
    assert cfg.max_steps == 600  # 300 s at 0.5 s
    assert math.degrees(2 * cfg.radar_half_angle_rad) == pytest.approx(120.0)


def test_speed_ratio_sets_the_enemy_maximum():
    assert ScenarioConfig(speed_ratio=4).evader_speed_max_m_s == pytest.approx(10.0)


def test_toml_round_trip(tmp_path):
    cfg = ScenarioConfig(n_nfz=10, speed_ratio=2.0)
    path = tmp_path / "s.toml"
    path.write_text(cfg.to_toml())
    assert ScenarioConfig.load(path) == cfg


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("width_m = 400\ncapture_radius = 5\n")
    with pytest.raises(ConfigError, match="capture_radius"):
        ScenarioConfig.load(path)


def test_out_of_range_names_field_value_and_range(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("dt_s = -1\n")
    with pytest.raises(ConfigError) as err:
        ScenarioConfig.load(path)
    message = str(err.value)
    assert "dt_s" in message and "-1" in message and "[0.01, 5.0]" in message and str(path) in message


@pytest.mark.parametrize("text, field", [
    ("n_nfz = 2.5\n", "n_nfz"),
    ("width_m = 'wide'\n", "width_m"),
    ("speed_ratio = nan\n", "speed_ratio"),
    ("n_pursuers_min = 5\nn_pursuers_max = 4\n", "n_pursuers_min"),
])
def test_bad_values(tmp_path, text, field):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=field):
        ScenarioConfig.load(path)


def test_broken_toml_and_missing_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("width_m = = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        ScenarioConfig.load(path)
    with pytest.raises(ConfigError, match="cannot read"):
        ScenarioConfig.load(tmp_path / "missing.toml")
