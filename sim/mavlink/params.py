"""The SIM_* parameters: the world's limits as a vehicle reports them, by the scenario field each one is.

The SITL serves them read-only from its scenario (`sim.sitl.params`); the bridge reads them and refuses to fly a
policy against other limits (`bridge.setup.check_limits`). Real autopilots have none of them.
"""

from __future__ import annotations

# parameter name -> ScenarioConfig field, in the SITL's PARAM_VALUE index order
LIMIT_PARAMS = {"SIM_DT": "dt_s", "SIM_SPD_MIN": "pursuer_speed_min_m_s", "SIM_SPD_MAX": "pursuer_speed_max_m_s",
                "SIM_ACC_MAX": "accel_max_m_s2", "SIM_YAWRATE_MAX": "heading_rate_max_rad_s"}
LIMIT_PARAM_DOCS = {"SIM_DT": "s per world step", "SIM_SPD_MIN": "m/s minimum flying speed",
                    "SIM_SPD_MAX": "m/s maximum speed", "SIM_ACC_MAX": "m/s^2 linear acceleration limit",
                    "SIM_YAWRATE_MAX": "rad/s turn-rate limit"}
PA_RADIUS_PARAM = "SIM_PA_RADIUS"    # m radius of the protected asset (rally point 0)
