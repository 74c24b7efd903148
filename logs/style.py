"""Colours and sizes shared by the Rerun picture and the Foxglove scene (RGBA, 0-255).

The viewer screenshot test looks for these exact colours, so each class has one distinct, saturated colour.
"""

PURSUER_RGBA = (40, 120, 255, 255)     # blue
EVADER_RGBA = (255, 40, 40, 255)       # red
PA_RGBA = (40, 200, 80, 255)           # green: the protected asset
NFZ_RGBA = (255, 170, 0, 255)          # orange: no-fly zones
BATTLEFIELD_RGBA = (200, 200, 200, 255)
RADAR_RGBA = (120, 180, 255, 110)
ENCIRCLE_RGBA = (255, 255, 255, 200)
CAPTURE_RGBA = (255, 0, 255, 255)      # magenta marker
BREACH_RGBA = (255, 255, 0, 255)       # yellow marker
LOST_RGBA = (128, 128, 128, 255)
LABEL_RGBA = (230, 230, 230, 255)

UAV_RADIUS_M = 6.0        # drawn size of a UAV (not its physical size)
HEADING_LENGTH_M = 18.0   # drawn heading arrow
TRAIL_STEPS = 60          # positions kept in each UAV's trail
MARKER_RADIUS_M = 14.0


def unit(rgba: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    """The colour as floats in [0, 1] (Foxglove)."""
    return tuple(c / 255.0 for c in rgba)
