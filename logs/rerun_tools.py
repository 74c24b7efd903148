"""Running Rerun's own tools: the viewer binary (not the Python wrapper, so a caller can stop it by pid),
`rerun rrd verify`, and a headless screenshot. Analytics stay off and every file Rerun writes stays under a
config directory the caller chooses (`rerun_env`)."""

from __future__ import annotations

import ctypes.util
import json
import os
import shutil
import subprocess
from pathlib import Path

from logs.errors import LogError


def viewer_binary() -> Path:
    """The native `rerun` executable shipped in the rerun-sdk wheel (falls back to `rerun` on PATH)."""
    try:
        import rerun_cli

        candidate = Path(rerun_cli.__file__).resolve().parent / "rerun"
        if candidate.is_file():
            return candidate
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise LogError("the Rerun viewer is not installed (pip install rerun-sdk)")
    return Path(found)


def rerun_env(config_dir: str | Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for Rerun subprocesses with analytics disabled and its config/data under `config_dir`.

    Rerun reads `$XDG_CONFIG_HOME/rerun/analytics.json` (written here with analytics_enabled false) and keeps
    its data under `$XDG_DATA_HOME/rerun`; HOME and XDG_CACHE_HOME point inside `config_dir` too."""
    root = Path(config_dir).resolve()
    env = dict(os.environ if base is None else base)
    env.update({"HOME": str(root), "XDG_CONFIG_HOME": str(root / "config"), "XDG_DATA_HOME": str(root / "data"),
                "XDG_CACHE_HOME": str(root / "cache"), "RERUN_ANALYTICS": "0"})
    cfg_file = root / "config" / "rerun" / "analytics.json"
    if not cfg_file.exists():
        cfg_file.parent.mkdir(parents=True, exist_ok=True)
        cfg_file.write_text(json.dumps({
            "analytics_enabled": False, "analytics_id": "0" * 32, "metadata": {},
            "config_file_path": str(cfg_file), "data_dir_path": str(root / "data" / "rerun" / "analytics")}))
    return env


def analytics_enabled(env: dict[str, str]) -> bool:
    """What `rerun analytics config` reports under `env`."""
    out = subprocess.run([str(viewer_binary()), "analytics", "config"], env=env, capture_output=True, text=True,
                         timeout=30)
    return bool(json.loads(out.stdout)["analytics_enabled"])


def verify_rrd(path: str | Path, env: dict[str, str]) -> tuple[bool, str]:
    """`rerun rrd verify PATH`: (ok, its output)."""
    out = subprocess.run([str(viewer_binary()), "rrd", "verify", str(path)], env=env, capture_output=True,
                         text=True, timeout=120)
    return out.returncode == 0, (out.stdout + out.stderr).strip()


def vulkan_driver() -> str | None:
    """The first Vulkan ICD found (software lavapipe does), or None when the viewer cannot render."""
    if ctypes.util.find_library("vulkan") is None:
        return None
    for d in ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"):
        icds = sorted(Path(d).glob("*.json")) if Path(d).is_dir() else []
        if icds:
            return str(icds[0])
    return None


def screenshot(rrd: str | Path, out_png: str | Path, env: dict[str, str], size: str = "1280x800",
               timeout_s: float = 90.0) -> subprocess.CompletedProcess:
    """Render `rrd` with the headless viewer and save a PNG. The viewer is killed by pid on timeout. Its exit
    code proves nothing (it draws a welcome screen for a broken file): check the PNG.

    The recording is piped to the viewer's stdin: a file path goes through the viewer's local catalog, which
    loads chunks lazily, and the screenshot can be taken before they arrive; stdin loads it all first."""
    cmd = [str(viewer_binary()), "--headless", "--window-size", size, "--screenshot-to", str(out_png), "-"]
    with open(rrd, "rb") as stdin:
        proc = subprocess.Popen(cmd, env=env, stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            raise LogError(f"the headless viewer did not finish in {timeout_s:.0f} s (killed pid {proc.pid}):\n"
                           f"{out[-2000:]}") from None
    return subprocess.CompletedProcess(cmd, proc.returncode, out, "")
