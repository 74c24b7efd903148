"""Process faults over real sockets: the bridge killed mid-flight (vehicles hold on the setpoint timeout), the
SITL killed (the bridge says so, exits non-zero and commands nothing further), a lossy link (the bridge flies on).
"""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from swarm.faults.proxy import FaultProxy, LinkFaults

SPEEDUP = 5.0
RATE_HZ = SPEEDUP / 0.5          # one bridge tick per world step (dt = 0.5 s)
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def swarm(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "swarm.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=ENV, **kw)


class Lines:
    """A child's output lines, read in a thread; wait for a pattern."""

    def __init__(self, proc: subprocess.Popen):
        self.q, self.seen = queue.Queue(), []
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc) -> None:
        for line in iter(proc.stdout.readline, ""):
            self.q.put(line)

    def wait(self, pattern: str, timeout_s: float = 40.0) -> re.Match:
        deadline, rx = time.monotonic() + timeout_s, re.compile(pattern)
        while time.monotonic() < deadline:
            try:
                line = self.q.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            if m := rx.search(line):
                return m
        raise AssertionError(f"no /{pattern}/ in:\n{''.join(self.seen[-30:])}")

    def rest(self, timeout_s: float = 2.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                self.seen.append(self.q.get(timeout=0.1))
            except queue.Empty:
                pass
        return "".join(self.seen)


def kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


def fly_args(urls, *extra):
    return ["fly", *[a for u in urls for a in ("--connect", u)], "--arm", "--policy", "scripted",
            "--rate", f"{RATE_HZ:g}", "--connect-timeout", "20", "--mode", "acceleration", *extra]


def test_killed_bridge_leaves_the_vehicles_holding_and_its_log_readable(serve, tmp_path):
    sitl = serve(n_pursuers=3, speedup=SPEEDUP, seed=2)
    hold_step_s: dict[int, float] = {}

    def on_step(episode, result, sim_time_s: float) -> None:     # in the SITL's thread, after each step
        for v in sitl.vehicles:
            if v.timed_out and v.sysid not in hold_step_s:
                hold_step_s[v.sysid] = sim_time_s - sitl.cfg.dt_s     # the time of the step that held

    sitl.on_step = on_step
    bridge = swarm(*fly_args([e["tcp"] for e in sitl.endpoints],
                             "--out", str(tmp_path / "fly")))
    try:
        lines = Lines(bridge)
        lines.wait(r"flying 3 vehicle")
        deadline = time.monotonic() + 20
        while sitl.stats().get("setpoint", 0) < 3 * 10 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert all(v.in_air and v.mode.value == "GUIDED" and v.setpoint is not None for v in sitl.vehicles)
        bridge.send_signal(signal.SIGKILL)
        bridge.wait(10)
    finally:
        kill(bridge)
    timeout_s = sitl.vehicles[0].params.get("GUID_TIMEOUT")
    deadline = time.monotonic() + 3 * timeout_s / SPEEDUP + 5
    while not all(hold_step_s.get(v.sysid) for v in sitl.vehicles) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(hold_step_s) == 3, hold_step_s
    for v in sitl.vehicles:          # the first world step more than GUID_TIMEOUT after the last setpoint holds
        after_s = hold_step_s[v.sysid] - v.setpoint_us / 1e6
        assert timeout_s < after_s <= timeout_s + sitl.cfg.dt_s + 1e-6, (v.sysid, after_s)
    assert all(v.mode.value == "GUIDED" and v.in_air and not v.lost for v in sitl.vehicles)
    assert sitl.episode.outcome.name == "RUNNING"

    from logs.reader import open_run
    deadline = time.monotonic() + 10                   # the log's writer may outlive the killed bridge briefly
    while True:
        log = open_run(tmp_path / "fly" / "run.mcap")
        if log.n_messages or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert log.cut_short and log.n_messages > 0, log.describe()
    assert any(t.endswith("/to_vehicle") for t in log.message_counts), log.describe()


def _fly_until_the_sitl_dies(tmp_path):
    """A SITL child flown by a bridge child; the SITL is killed mid-flight. (rc, output, log path, kill time)."""
    sitl = swarm("sitl", "--base-port", "0", "--speedup", f"{SPEEDUP:g}", "--n-pursuers", "3", "--seed", "3",
                 "--no-log")
    bridge = None
    try:
        lines = Lines(sitl)
        urls = [lines.wait(rf"vehicle sysid {k}: (tcp:\S+)").group(1) for k in (1, 2, 3)]
        bridge = swarm(*fly_args(urls, "--out", str(tmp_path / "fly")))
        out = Lines(bridge)
        out.wait(r"flying 3 vehicle")
        time.sleep(1.0)
        killed_ns = time.time_ns()
        sitl.send_signal(signal.SIGKILL)
        sitl.wait(10)
        rc = bridge.wait(30)
        return rc, out.rest(), tmp_path / "fly" / "run.mcap", killed_ns
    finally:
        kill(sitl)
        if bridge is not None:
            kill(bridge)


@pytest.fixture(scope="module")
def sitl_killed(tmp_path_factory):
    return _fly_until_the_sitl_dies(tmp_path_factory.mktemp("killed"))


def test_killed_sitl_is_reported_and_nothing_is_commanded_after_it(sitl_killed):
    rc, text, log_path, killed_ns = sitl_killed
    assert re.search(r"vehicle \d lost: link closed", text) and "every vehicle lost" in text, text
    from logs.reader import open_run
    log = open_run(log_path)
    assert not log.cut_short, log.cut_short_reason
    messages = list(log.messages())
    lost_ns = {m.decoded["sysid"]: m.log_time_ns for m in messages
               if m.topic == "/link/events" and m.decoded["kind"] == "lost"}
    assert len(lost_ns) == 3 and min(lost_ns.values()) >= killed_ns, lost_ns
    sent = [(int(m.topic.split("/")[2]), m.log_time_ns) for m in messages if m.topic.endswith("/to_vehicle")]
    assert sent, "the log holds no frames sent to the vehicles"
    late = [(sysid, t) for sysid, t in sent if t > lost_ns[sysid]]
    assert not late, f"{len(late)} frames sent to vehicles after the bridge knew they were gone"


def test_killed_sitl_makes_the_bridge_exit_nonzero(sitl_killed):
    rc, text, _, _ = sitl_killed
    assert rc != 0, f"the bridge exited {rc} after its vehicles vanished"


def _scripted_pursuers():
    from policies.scripted import pursuers
    return pursuers


def test_bridge_flies_on_when_the_link_turns_lossy_delaying_and_reordering(serve, cfg):
    from bridge.session import Bridge, BridgeOptions
    from bridge.setpoints import SetpointMode     # acceleration: right at any speedup (velocity is not)

    sitl = serve(n_pursuers=3, speedup=SPEEDUP, seed=4)
    with FaultProxy([e["tcp"] for e in sitl.endpoints], seed=5) as proxy:
        lines = []

        def say(line: str) -> None:
            lines.append(line)
            if line.startswith("flying"):         # set up on a clean link, then 20% loss both ways
                proxy.set_faults(LinkFaults(loss=0.2, delay_s=0.01, jitter_s=0.02))

        bridge = Bridge(cfg, _scripted_pursuers(), BridgeOptions(proxy.urls, arm=True, rate_hz=RATE_HZ,
                                                                 mode=SetpointMode.ACCELERATION, duration_s=6.0,
                                                                 connect_timeout_s=10.0), say=say)
        report = bridge.fly()
    c = report.control
    assert c.ended == "duration reached" and not c.lost, (c.ended, c.lost, lines)
    assert c.ticks >= 0.8 * 6.0 * RATE_HZ
    assert proxy.counters["to_vehicle_dropped"] > 0 and proxy.counters["from_vehicle_dropped"] > 0
    assert all(v.in_air and not v.lost for v in sitl.vehicles)      # flying; held at the end (duration)


def test_setup_over_a_lossy_link_flies_or_fails_clearly_and_holds(serve, cfg):
    from bridge.errors import BridgeError
    from bridge.session import Bridge, BridgeOptions

    sitl = serve(n_pursuers=3, speedup=SPEEDUP, seed=6)
    with FaultProxy([e["tcp"] for e in sitl.endpoints], LinkFaults(loss=0.2), seed=7) as proxy:
        lines = []
        bridge = Bridge(cfg, _scripted_pursuers(), BridgeOptions(proxy.urls, arm=True, rate_hz=RATE_HZ,
                                                                 duration_s=2.0, connect_timeout_s=10.0),
                        say=lines.append)
        try:
            report = bridge.fly()
        except BridgeError as err:
            assert str(err) and any(line.startswith("hold sent") for line in lines), lines
            assert not any(v.armed and v.mode.value == "GUIDED" for v in sitl.vehicles)
            return
    assert report.control.ended == "duration reached"
