"""`swarm scenario show | import | export`: scenarios a user writes (a `[layout]` table, sim.layout).

    swarm scenario show scenarios/narrow_approach.toml              # what is fixed, what is drawn, and a picture
    swarm scenario import site.plan --out site.toml --pa-rally 0    # a QGroundControl plan into a scenario
    swarm scenario export site.toml --plan site.plan                # and back, for QGroundControl to open
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swarm import options


def register(subparsers) -> None:
    p = subparsers.add_parser("scenario", help="show a scenario's layout; import / export QGroundControl plans",
                              description=__doc__, formatter_class=options.RawDescriptionDefaultsOnceFormatter)
    sub = p.add_subparsers(dest="scenario_command", metavar="ACTION", required=True)

    show = sub.add_parser("show", help="print the fixed layout and the random parts, and draw the site")
    show.add_argument("file", type=options.existing_file, metavar="FILE.toml")
    show.add_argument("--png", type=options.output_file_path, metavar="FILE.png",
                      help="picture to write (default: FILE with .png)")
    show.set_defaults(func=run_show)

    imp = sub.add_parser("import", help="a QGroundControl .plan into a scenario TOML",
                         description="Exclusion circles become NFZs, the inclusion fence's bounding box the "
                                     "battlefield (none: a 500 m square around the PA), rally points the pursuers' "
                                     "starts. Exclusion polygons are refused (the world's NFZs are circles).")
    imp.add_argument("plan", type=options.existing_file, metavar="FILE.plan")
    imp.add_argument("--out", type=options.output_file_path, required=True, metavar="FILE.toml")
    where = imp.add_mutually_exclusive_group()
    where.add_argument("--pa-lat", type=options.number(-90, 90), metavar="DEG", help="PA latitude (with --pa-lon)")
    where.add_argument("--pa-rally", type=options.non_negative_int, metavar="N",
                       help="the PA is rally point N (0-based), which is then no pursuer start")
    where.add_argument("--pa-home", action="store_true", help="the PA is the plan's planned home position")
    imp.add_argument("--pa-lon", type=options.number(-180, 180), metavar="DEG", help="PA longitude (with --pa-lat)")
    imp.add_argument("--pa-radius-m", type=options.scenario_field("pa_radius_m"), metavar="M",
                     help="PA radius (default: the scenario's pa_radius_m)")
    imp.set_defaults(func=run_import)

    exp = sub.add_parser("export", help="a scenario TOML into a QGroundControl .plan")
    exp.add_argument("file", type=options.existing_file, metavar="FILE.toml")
    exp.add_argument("--plan", type=options.output_file_path, required=True, metavar="FILE.plan")
    exp.set_defaults(func=run_export)


def run_show(args: argparse.Namespace) -> int:
    from swarm.common import load_scenario
    from swarm.scenario_picture import describe, save_picture

    cfg = load_scenario(args.file)
    png = args.png or Path(args.file).with_suffix(".png")
    print(f"{args.file}:")
    for line in describe(cfg):
        print(f"  {line}")
    save_picture(png, cfg, title=Path(args.file).name)
    print(f"picture: {png}")
    return 0


def run_import(args: argparse.Namespace) -> int:
    from swarm.errors import UserError
    from swarm.plan_file import PaChoice, plan_to_toml, read_plan

    if (args.pa_lat is None) != (args.pa_lon is None):
        raise UserError("--pa-lat and --pa-lon go together")
    pa = PaChoice(latlon_deg=None if args.pa_lat is None else (args.pa_lat, args.pa_lon),
                  rally_index=args.pa_rally, home=args.pa_home, radius_m=args.pa_radius_m)
    text = plan_to_toml(read_plan(args.plan), pa, source=Path(args.plan).name)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"swarm scenario import: {args.plan} -> {args.out} (check it with: swarm scenario show {args.out})")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from sim.sitl.geo import Origin
    from swarm.common import load_scenario
    from swarm.plan_file import scenario_to_plan

    cfg = load_scenario(args.file)
    origin = Origin()
    plan, notes = scenario_to_plan(cfg, (origin.lat_deg, origin.lon_deg))
    args.plan.parent.mkdir(parents=True, exist_ok=True)
    args.plan.write_text(json.dumps(plan, indent=4) + "\n")
    print(f"swarm scenario export: {args.file} -> {args.plan} ({len(plan['geoFence']['circles'])} exclusion "
          f"circle(s), the battlefield as an inclusion polygon, {len(plan['rallyPoints']['points'])} rally point(s))")
    for note in notes:
        print(f"  note: {note}")
    return 0
