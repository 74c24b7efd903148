"""The SITL's two clocks. Simulated time is integer microseconds since the SITL started.

- `RealTimeClock(speedup F)`: simulated time runs F times the wall clock; the world steps every dt of it.
  Between steps, telemetry reports the last step's state at the current simulated time. If the loop falls a
  step behind it steps at once and re-anchors (counted in `late_ticks`), so the world never skips a step.
- `LockstepClock`: simulated time moves only when the world steps. The world steps as soon as every awaited
  vehicle (armed, flying, GUIDED) has sent a setpoint since the last step; if some are silent it steps after
  `timeout_s` of wall time (counted in `timeouts`); with no vehicle awaited (nobody flying in GUIDED, or every
  pursuer ready and the episode about to start) it paces itself like the real-time clock.
"""

from __future__ import annotations


class RealTimeClock:
    def __init__(self, dt_s: float, speedup: float = 1.0):
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.dt_us = int(round(dt_s * 1e6))
        self.speedup = speedup
        self.tick_us = 0          # simulated time of the last step
        self._anchor_wall: float | None = None
        self.late_ticks = 0

    def start(self, wall: float) -> None:
        self._anchor_wall = wall

    def _sim_us(self, wall: float) -> int:
        return int((wall - self._anchor_wall) * self.speedup * 1e6)

    def now_us(self, wall: float) -> int:
        return min(self._sim_us(wall), self.tick_us + self.dt_us)

    def tick_due(self, wall: float, ready: bool | None) -> bool:
        return self._sim_us(wall) >= self.tick_us + self.dt_us

    def advance(self, wall: float, all_ready: bool = True) -> None:
        self.tick_us += self.dt_us
        if self._sim_us(wall) > self.tick_us + self.dt_us:      # a whole step behind: re-anchor
            self.late_ticks += 1
            self._anchor_wall = wall - self.tick_us / (self.speedup * 1e6)

    def wall_of(self, sim_us: int) -> float:
        return self._anchor_wall + sim_us / (self.speedup * 1e6)

    def next_tick_wall(self, ready: bool | None) -> float:
        return self.wall_of(self.tick_us + self.dt_us)


class LockstepClock:
    def __init__(self, dt_s: float, timeout_s: float = 1.0, speedup: float = 1.0):
        if not timeout_s > 0 or not speedup > 0:
            raise ValueError(f"lockstep timeout and speedup must be > 0, got {timeout_s}, {speedup}")
        self.dt_us = int(round(dt_s * 1e6))
        self.timeout_s = timeout_s
        self.idle_step_s = dt_s / speedup
        self.tick_us = 0
        self._last_wall = 0.0
        self.timeouts = 0
        self.late_ticks = 0

    def start(self, wall: float) -> None:
        self._last_wall = wall

    def now_us(self, wall: float) -> int:
        return self.tick_us

    def tick_due(self, wall: float, ready: bool | None) -> bool:
        if ready is True:
            return True
        return wall >= self.next_tick_wall(ready)

    def advance(self, wall: float, all_ready: bool = True) -> None:
        if not all_ready:
            self.timeouts += 1
        self.tick_us += self.dt_us
        self._last_wall = wall

    def wall_of(self, sim_us: int) -> float:
        return self._last_wall + max(0, sim_us - self.tick_us) / 1e6

    def next_tick_wall(self, ready: bool | None) -> float:
        return self._last_wall + (self.idle_step_s if ready is None else self.timeout_s)
