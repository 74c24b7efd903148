"""The typed training configuration: `TrainConfig` holds `TD3Config` and `EvoConfig`; unknown keys are errors.

A training config file is TOML with optional tables `[train]`, `[td3]`, `[evo]` and `[scenario]` (scenario keys
override `sim.config.ScenarioConfig` defaults for training only). `algo` presets the GA flags: `ga-td3` is
GM-TD3 with both the MMD term and the stable mutation switched off; `td3` has no population.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.air import AirRanges
from sim.config import ConfigError, ScenarioConfig
from policies.evolution import EvoConfig
from policies.imitation import ImitationConfig
from policies.residual import BASES
from policies.run_folder import documented as _h
from policies.td3 import TD3Config

ALGOS = ("td3", "ga-td3", "gm-td3")
VALIDATION_RULES = ("mean", "vs_scripted", "vs_base")
_STRING_LISTS = {"more_evaders"}   # list-valued keys whose items are strings (the other lists hold numbers)


@dataclass(frozen=True)
class TrainConfig:
    algo: str = _h("gm-td3", "td3 | ga-td3 | gm-td3")
    episodes: int = _h(3000, "training episodes (all worlds of all individuals count; the paper: 3000)")
    seed: int = _h(0, "root seed; every generator is split from it")
    worlds_per_individual: int = _h(4, "M: episodes flown per individual per generation (in one batched world)")
    td3_worlds: int = _h(4, "episodes flown per generation by the TD3 actor (with exploration noise); "
                            "td3 alone flies (population_size + 1) * worlds_per_individual so budgets match")
    demo_worlds: int = _h(0, "not in the paper: episodes per generation flown by the scripted pursuers "
                             "(policies.scripted) whose transitions also go into R (off-policy demonstrations); 0 = off")
    speed_ratios: tuple = _h((), "not in the paper: enemy/pursuer speed ratios cycled generation by generation "
                                 "(empty: the scenario's speed_ratio only)")
    mix_speed_ratios: bool = _h(False, "not in the paper: fly every one of `speed_ratios` in every generation "
                                       "(worlds_per_individual / td3_worlds / demo_worlds each) and rank by the mean "
                                       "fitness over them, instead of cycling one ratio per generation")
    grad_steps_per_generation: int = _h(400, "TD3 gradient steps per generation (pursuer and, if trained, enemy)")
    warmup_transitions: int = _h(2000, "pursuer transitions in the buffer before gradient steps start")
    replay_capacity: int = _h(300_000, "shared replay buffer R (pursuer transitions); the enemy's is a third")
    sync_period: int = _h(1, "generations between TD3-actor injections into the population (if better than the worst)")
    checkpoint_every: int = _h(5, "generations between resumable checkpoints")
    evader: str = _h("td3", "td3 (co-trained, as in the paper) | scripted | PATH of a frozen enemy actor checkpoint")
    common_worlds: bool = _h(True, "not in the paper: every individual of the population flies the same worlds in a "
                                   "generation (common random numbers), so fitness differences come from the actors, "
                                   "not from the draw of worlds; the TD3 actor and the demonstrations keep their own")
    elite_mean_fitness: bool = _h(True, "not in the paper: an elite carried over unchanged is ranked by the mean fitness "
                                        "of all the generations it has flown, not the latest alone (a lucky draw does "
                                        "not keep a worse actor on top)")
    scripted_evader_share: float = _h(0.0, "not in the paper: with evader = td3 or a frozen enemy PATH, the share of "
                                           "every group's episodes flown against the scripted enemy instead, so the "
                                           "pursuers learn against both (a co-trained enemy learns from its own "
                                           "episodes); validation then flies against both")
    attacker_share: float = _h(0.0, "not in the paper: with evader = 'scripted', the share of every group's episodes "
                                    "flown against the reference suite's planning and feinting attackers instead "
                                    "(policies.enemies; alternately, planning first), the rest against the scripted "
                                    "enemy; validation then flies against all three")
    more_evaders: tuple = _h((), "not in the paper: further frozen enemy actor checkpoints (PATH, or PATH+safety to "
                                 "fly one through the safety layer) that take turns with `evader` (a PATH too) over "
                                 "the worlds not flown against the scripted enemy, world by world; validation flies "
                                 "against each")
    evader_safety: bool = _h(False, "not in the paper: the enemy actor (co-trained, or a frozen checkpoint) flies "
                                    "through the safety layer of policies.safety in training and validation (the "
                                    "enemy's transitions keep the action it flew); a co-trained evader.pt records "
                                    "it and is flown through the layer wherever it is loaded")
    validation_episodes: int = _h(200, "episodes (validation seed) per speed ratio that choose the shipped actor among the "
                                       "TD3 actor and the population's best `validation_candidates`; with `speed_ratios` "
                                       "every ratio is validated and the mean capture rate decides")
    validation_candidates: int = _h(1, "population ranks (fittest first) validated besides the TD3 actor")
    validation_rule: str = _h("mean", "how the validation picks the shipped actor: 'mean' (highest mean capture rate "
                                      "over the ratios) or 'vs_scripted' (not in the paper: the largest worst-ratio "
                                      "margin of capture rate over the scripted pursuit on the same episodes) or 'vs_base' "
                                      "(the same margin over the residual's base, `residual_base`)")
    validation_seed: int = _h(10_000, "seed of the validation episodes (held out from training and from test seeds)")
    torch_threads: int = _h(1, "torch intra-op threads (1 measured fastest on 2 shared cores)")
    init_actor: str = _h("", "not in the paper: where the TD3 actor and every individual start: '' (random), "
                             "'imitation' (behaviour cloning of the scripted pursuit first, policies.imitation, "
                             "settings in [imitation]), 'zero' (random layers, a zero last layer: the actor "
                             "outputs 0, the start for `residual_scale`) or the PATH of an actor checkpoint")
    residual_scale: float = _h(0.0, "not in the paper: > 0 makes the pursuer actor a correction on a scripted "
                                    "pursuit (`residual_base`), action = clip(base + residual_scale x actor) in "
                                    "tanh units; the checkpoints carry it (0: the actor's action alone, as in the "
                                    "paper)")
    residual_base: str = _h("scripted", "not in the paper: the pursuit a residual actor corrects, one of "
                                        "policies.residual.BASES: 'scripted' (policies.scripted) or 'hunting' "
                                        "(policies.hunting: a hunter goes after an enemy that stands off); the "
                                        "checkpoints carry it")
    td3: TD3Config = field(default_factory=TD3Config)
    evo: EvoConfig = field(default_factory=EvoConfig)
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    scenario: dict = field(default_factory=dict)
    air: dict = field(default_factory=dict)   # not in the paper: the imperfect world trained in (`sim.air.AirRanges`
                                              # keys, each a number or [low, high] drawn per episode; the rollouts and
                                              # the validation fly in it); empty: still air, perfect sensors

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ConfigError(f"algo = {self.algo!r}: expected one of {', '.join(ALGOS)}")
        for name in ("episodes", "worlds_per_individual", "td3_worlds", "sync_period", "checkpoint_every",
                     "validation_candidates"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} = {getattr(self, name)}: must be at least 1")
        if not 0.0 <= self.scripted_evader_share <= 1.0:
            raise ConfigError(f"scripted_evader_share = {self.scripted_evader_share}: must be in [0, 1]")
        if self.scripted_evader_share > 0 and self.evader == "scripted":
            raise ConfigError("scripted_evader_share needs evader = 'td3' or the PATH of a frozen enemy (an enemy to "
                              "share the worlds with; evader = 'scripted' flies every world against the scripted one)")
        if not 0.0 <= self.attacker_share <= 1.0:
            raise ConfigError(f"attacker_share = {self.attacker_share}: must be in [0, 1]")
        if self.attacker_share > 0 and self.evader != "scripted":
            raise ConfigError(f"attacker_share needs evader = 'scripted' (not {self.evader!r}): the attackers share "
                              "the worlds with the scripted enemy")
        if self.evader_safety and self.evader == "scripted":
            raise ConfigError("evader_safety needs evader = 'td3' or the PATH of a frozen enemy actor (the scripted "
                              "enemy keeps clear of the edge and the NFZs by itself)")
        if self.more_evaders:
            if self.evader in ("td3", "scripted"):
                raise ConfigError(f"more_evaders needs evader = the PATH of a frozen enemy actor (not {self.evader!r}): "
                                  "the frozen enemies take turns over the worlds")
            for spec in self.more_evaders:
                if not isinstance(spec, str) or spec in ("td3", "scripted"):
                    raise ConfigError(f"more_evaders entry {spec!r}: must be the PATH of a frozen enemy actor "
                                      "checkpoint (PATH+safety: flown through the safety layer)")
        if self.validation_rule not in VALIDATION_RULES:
            raise ConfigError(f"validation_rule = {self.validation_rule!r}: expected one of {', '.join(VALIDATION_RULES)}")
        if not 0.0 <= self.residual_scale <= 2.0:
            raise ConfigError(f"residual_scale = {self.residual_scale}: must be in [0, 2]")
        if self.residual_base not in BASES:
            raise ConfigError(f"residual_base = {self.residual_base!r}: expected one of {', '.join(sorted(BASES))}")
        if self.residual_base != "scripted" and self.residual_scale == 0:
            raise ConfigError(f"residual_base = {self.residual_base!r} needs residual_scale > 0 (without it the "
                              "actor flies alone and has no base)")
        if self.residual_scale > 0 and self.init_actor == "imitation":
            raise ConfigError("residual_scale > 0 with init_actor = 'imitation': the clone imitates the whole "
                              "scripted action, not a correction to it; use init_actor = 'zero'")
        if self.algo != "td3" and self.evo.population_size < 2:
            raise ConfigError(f"evo.population_size = {self.evo.population_size}: {self.algo} needs at least 2")
        self.scenario_config()  # validates the overrides
        for ratio in self.speed_ratios:
            self.scenario_config().replace(speed_ratio=ratio)

    @property
    def population_size(self) -> int:
        return 0 if self.algo == "td3" else self.evo.population_size

    def scenario_config(self) -> ScenarioConfig:
        return ScenarioConfig.from_dict({**ScenarioConfig().to_dict(), **self.scenario}, where="scenario overrides")

    def air_ranges(self) -> AirRanges | None:
        """The `[air]` table as `sim.air.AirRanges` (domain randomisation), None when it is empty or all off."""
        if not self.air:
            return None
        ranges = AirRanges.from_dict(self.air, where="[air]")
        return ranges if ranges.active else None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "train config") -> "TrainConfig":
        data = dict(data)
        td3 = _typed(TD3Config, data.pop("td3", {}), f"{where} [td3]")
        evo = _typed(EvoConfig, data.pop("evo", {}), f"{where} [evo]")
        imitation = _typed(ImitationConfig, data.pop("imitation", {}), f"{where} [imitation]")
        scenario = data.pop("scenario", {})
        if not isinstance(scenario, dict):
            raise ConfigError(f"{where} [scenario]: expected a table")
        air = data.pop("air", {})
        if not isinstance(air, dict):
            raise ConfigError(f"{where} [air]: expected a table")
        try:
            AirRanges.from_dict(air, where=f"{where} [air]")
        except ValueError as err:
            raise ConfigError(str(err)) from None
        base = _typed(cls, data, where, skip=("td3", "evo", "scenario", "imitation", "air"))
        return dataclasses.replace(base, td3=td3, evo=evo, imitation=imitation, scenario=dict(scenario), air=dict(air))

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except OSError as err:
            raise ConfigError(f"{path}: cannot read ({err.strerror})") from None
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{path}: not valid TOML ({err})") from None
        unknown = set(data) - {"train", "td3", "evo", "imitation", "scenario", "air"}
        if unknown:
            raise ConfigError(f"{path}: unknown table(s) {', '.join(sorted(unknown))}; "
                              f"known: train, td3, evo, imitation, scenario, air")
        merged = {**data.get("train", {}), "td3": data.get("td3", {}), "evo": data.get("evo", {}),
                  "imitation": data.get("imitation", {}), "scenario": data.get("scenario", {}),
                  "air": data.get("air", {})}
        return cls.from_dict(merged, where=str(path))


def algo_preset(cfg: TrainConfig) -> TrainConfig:
    """Apply `algo` to the GA flags: ga-td3 switches off MMD and the stable mutation; gm-td3 switches both on."""
    if cfg.algo == "ga-td3":
        return dataclasses.replace(cfg, evo=dataclasses.replace(cfg.evo, mmd=False, stable_mutation=False))
    return cfg


def _typed(kind: type, data: dict, where: str, skip: tuple[str, ...] = ()) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table of keys")
    fields = {f.name: f for f in dataclasses.fields(kind) if f.name not in skip}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; known keys: {', '.join(sorted(fields))}")
    for name, value in data.items():
        default = fields[name].default
        if default is dataclasses.MISSING:
            continue
        if isinstance(default, tuple):
            item, what = (str, "strings") if name in _STRING_LISTS else ((int, float), "numbers")
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, item) for v in value):
                raise ConfigError(f"{where}: {name} = {value!r}: expected a list of {what}")
            continue
        ok = (isinstance(value, bool) if isinstance(default, bool)
              else isinstance(value, (int, float)) and not isinstance(value, bool) if isinstance(default, float)
              else isinstance(value, int) and not isinstance(value, bool) if isinstance(default, int)
              else isinstance(value, type(default)))
        if not ok:
            raise ConfigError(f"{where}: {name} = {value!r}: expected {type(default).__name__}")
    def cast(k: str, v: Any) -> Any:
        default = fields[k].default
        if isinstance(default, tuple):
            return tuple(v) if k in _STRING_LISTS else tuple(float(x) for x in v)
        return float(v) if isinstance(default, float) else v

    return kind(**{k: cast(k, v) for k, v in data.items()})
