"""The ``motiongraph`` command line.

Every command exits 0 on success. Bad input or usage prints one line to stderr and exits
2, with no traceback and no output file left behind (outputs are written to a temporary
file and renamed).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .errors import MotionGraphError
from .util import make_folder

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def _out_path(path: str) -> Path:
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise MotionGraphError(f"cannot write {p}: folder {parent} does not exist")
    if p.is_dir():
        raise MotionGraphError(f"cannot write {p}: it is a folder")
    if p.exists() and not p.is_file():
        raise MotionGraphError(f"cannot write {p}: not a regular file (a device, pipe or socket)")
    return p


def _read(path, args=None):
    from . import bvh
    kw = {}
    if args is not None and getattr(args, "in_units", None):
        kw["units"] = args.in_units
    if args is not None and getattr(args, "up", None):
        kw["up"] = args.up
    m = bvh.read(path, **kw)
    legs = _legs_option(args)
    if legs:
        m = m.with_(skeleton=m.skeleton.with_legs(*legs))
    _warn(up_warnings(m, path, kw.get("up", "y")))
    return m


def _legs_option(args, command: str = "") -> tuple | None:
    """``(left, right)`` joint names from ``--left-leg``/``--right-leg``, or None."""
    legs = [getattr(args, f"{side}_leg", None) if args is not None else None for side in ("left", "right")]
    if not any(legs):
        return None
    if not all(legs):
        raise _UsageError(f"motiongraph{' ' + command if command else ''}: --left-leg and --right-leg go together")
    return tuple(tuple(n.strip() for n in leg.split(",")) for leg in legs)


def up_warnings(motion, path, up: str = "y") -> list[str]:
    """A warning where the motion, read with ``up``, does not stand along Y
    (:func:`motiongraph.bvh.standing_axis`): the file's up axis is likely another."""
    from .bvh import standing_axis
    s = standing_axis(motion)
    if s is None:
        return []
    size = f"{s.height:.2f} m tall along it, {s.height_y:.2f} m along Y"
    if up == "z":
        along = {0: "X", 2: "Y"}[s.axis]   # read Z-up, the file's Y is the motion's Z
        hint = "it may be Y-up: read it without --up z" if along == "Y" else "check its up axis"
        return [f"{path}: read with --up z, the body stands along the file's {along} axis ({size}): {hint}"]
    along = "XYZ"[s.axis]
    hint = "if the file is Z-up, read it with --up z" if along == "Z" else "check the file's up axis"
    return [f"{path}: the body stands along {along}, not Y ({size}): {hint}"]


def _travelled(m) -> float:
    """Ground distance of the root, sampled every 0.25 s to leave out the sway of a step."""
    g = m.positions[:, m.skeleton.root][:, [0, 2]]
    step = max(1, int(round(0.25 * m.fps)))
    import numpy as np
    idx = np.unique(np.r_[np.arange(0, len(g), step), len(g) - 1])
    return float(np.sum(np.linalg.norm(np.diff(g[idx], axis=0), axis=1)))


# -- commands --------------------------------------------------------------------
def cmd_info(args) -> int:
    import numpy as np
    m = _read(args.file, args)
    sk = m.skeleton
    try:
        legs = {k: {"hip": sk.names[v.hip], "knee": sk.names[v.knee], "ankle": sk.names[v.ankle],
                    "toe": sk.names[v.toe]} for k, v in sk.legs.items()}
    except MotionGraphError:
        legs = None
    info = {
        "file": str(args.file), "joints": sk.num_joints, "frames": m.num_frames, "fps": m.fps,
        "duration_s": round(m.duration, 4), "units": m.units.name, "metres_per_unit": m.units.scale,
        "root": sk.names[sk.root], "feet": legs,
        "distance_m": round(_travelled(m), 4),
        "rotation_orders": sorted({sk.rotation_order(j) for j in range(sk.num_joints)} - {""}),
        "stretch": None if m.stretch is None else {
            "joints": [sk.names[j] for j in np.flatnonzero(np.any(m.stretch != 1.0, axis=0))],
            "max": round(float(m.stretch.max() - 1.0), 4), "min": round(float(m.stretch.min() - 1.0), 4)},
    }
    from . import metrics
    per_frame = metrics.pops(m).per_frame
    info["jumps"] = [{"frame": int(t), "accel_m_s2": round(float(per_frame[t]), 1)} for t in metrics.jumps(m)]
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        feet = ", ".join(f"{k} {v['ankle']}/{v['toe']}" for k, v in legs.items()) if legs else "not found"
        print(f"{info['file']}: {info['joints']} joints, {info['frames']} frames at {m.fps:g} fps "
              f"({m.duration:.2f} s)")
        print(f"  units: {m.units.name} ({m.units.scale:g} m per unit), root joint {info['root']}")
        print(f"  feet: {feet}")
        print(f"  distance travelled: {info['distance_m']:.2f} m")
        if info["stretch"]:
            st = info["stretch"]
            print(f"  bones stretched (a constrained edit's output): {', '.join(st['joints'])}, "
                  f"by up to {100 * st['max']:.1f}%")
        if info["jumps"]:
            shown = ", ".join(f"frame {j['frame']} ({j['accel_m_s2']:.0f} m/s^2)" for j in info["jumps"][:10])
            more = f" and {len(info['jumps']) - 10} more" if len(info["jumps"]) > 10 else ""
            print(f"  pose jumps (a T-pose frame or a capture glitch; an edit's acceleration warning leaves "
                  f"them out): {shown}{more}")
    return 0


def cmd_convert(args) -> int:
    from . import bvh
    out = _out_path(args.out)
    m = _read(args.input, args)
    if args.fps is not None:
        m = m.resample(args.fps)
    if args.mirror:
        m = m.mirror()
    bvh.write(m, out, units=args.units)
    print(f"wrote {out} ({m.num_frames} frames at {m.fps:g} fps)")
    return 0


def _add_read_options(p):
    p.add_argument("--in-units", choices=["m", "cm", "mm", "in", "cmu"], default=None,
                   help="unit of the input file (default: detected from the skeleton size)")
    p.add_argument("--up", choices=["y", "z"], default="y", help="up axis of the input file")
    for side in ("left", "right"):
        p.add_argument(f"--{side}-leg", metavar="HIP,KNEE,ANKLE,TOE", default=None,
                       help=f"the {side} leg's joints by name, each the parent of the next (default: found "
                            "from the joint names)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="motiongraph", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True

    s = sub.add_parser("info", help="describe a BVH file")
    s.add_argument("file")
    s.add_argument("--json", action="store_true")
    _add_read_options(s)
    s.set_defaults(func=cmd_info)

    s = sub.add_parser("convert", help="rewrite a BVH file in other units, fps, or mirrored")
    s.add_argument("input")
    s.add_argument("out")
    s.add_argument("--units", choices=["m", "cm", "mm", "in", "cmu"], default=None,
                   help="units of the written file (default: as read)")
    s.add_argument("--fps", type=float, default=None)
    s.add_argument("--mirror", action="store_true", help="swap left and right")
    _add_read_options(s)
    s.set_defaults(func=cmd_convert)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return p


def cmd_path(args) -> int:
    from .path import fit_path
    from .util import atomic_write_text
    out = _out_path(args.out)
    m = _read(args.input, args)
    fit = fit_path(m, knots=args.knots)
    data = fit.path.to_json()
    data["source"] = str(args.input)
    atomic_write_text(out, json.dumps(data, indent=1) + "\n")
    print(f"wrote {out}: {len(fit.path.control_points)} control points, {fit.path.length:.2f} m")
    return 0


def cmd_edit(args) -> int:
    from . import bvh
    from .curves import load_curve
    from .edit import coverage, factor
    out = _out_path(args.out)
    if (args.path is None) == (not args.straighten):
        raise _UsageError("motiongraph edit: give --path CURVE or --straighten")
    if args.calm != 0 and not (math.isfinite(args.calm) and args.calm >= 1.0):
        raise _UsageError(f"motiongraph edit: --calm: expected 0 (never) or a factor of at least 1, got {args.calm:g}")
    from .solve import STRETCH_LIMIT
    if not (math.isfinite(args.max_crouch) and args.max_crouch >= 0.0):
        raise _UsageError(f"motiongraph edit: --max-crouch: expected metres >= 0, got {args.max_crouch:g}")
    if not (math.isfinite(args.max_stretch) and 0.0 <= args.max_stretch <= STRETCH_LIMIT):
        raise _UsageError(f"motiongraph edit: --max-stretch: expected a share of the bone from 0 to {STRETCH_LIMIT:g}, "
                          f"got {args.max_stretch:g}")
    if args.plants is not None and args.no_constraints:
        raise _UsageError("motiongraph edit: --plants and --no-constraints exclude each other (the raw edit keeps "
                          "no footplants)")
    m = _read(args.input, args)
    f = factor(m, knots=args.knots)
    new = f.path.straightened() if args.straighten else load_curve(args.path, svg_scale=args.svg_scale)
    edited, solved = _edit_with_constraints(f, new, args)
    bvh.write(edited, out, units=args.units)
    cov = coverage(f, new, timing=args.timing, offset=args.offset)
    reach = ""
    if solved is not None:       # how far the solver went to keep the plants (DESIGN: the edit's reach)
        reach = f"; pelvis lowered up to {100 * solved.crouch.depth:.1f} cm"
        if solved.stretch:
            reach += f", legs stretched up to {100 * solved.stretch.amount:.1f}%"
        if len(solved.calmed):
            from .solve import _span
            reach += f"; legs refined around {_span(solved.calmed)} where the per-frame solve sped them up"
    print(f"wrote {out}: {edited.num_frames} frames along a {new.length:.2f} m path ({args.timing} timing), "
          f"covering {100 * cov.covered:.0f}% of it" + (f", {cov.overshoot:.1f} m past its end" if cov.overshoot > 0.05
                                                          else "") + reach)
    _warn(coverage_warnings(cov) + accel_warnings(m, edited, refined=bool(args.refine) and solved is not None))
    return 0


def _warn(lines) -> None:
    """Each line to stderr as a ``motiongraph: warning:``."""
    for w in lines:
        print(f"motiongraph: warning: {w}", file=sys.stderr)


COVERAGE_WARN = 0.9      # share of the curve below which an edit is reported as short
OVERSHOOT_WARN = 0.5     # metres past the curve's end beyond which an edit is reported
ACCEL_WARN = 1.5         # times the clip's largest joint acceleration past which an edit is reported


def accel_warnings(original, edited, *, refined: bool = False) -> list:
    """A one-line warning naming the frames where the edit's joint acceleration passes
    ``ACCEL_WARN`` times the clip's own largest (DESIGN "Measures per stage": pops); it
    suggests ``--refine`` unless the edit was ``refined`` already."""
    import numpy as np
    from . import metrics
    from .solve import _span
    jumps = metrics.jumps(original)       # a T-pose first frame: no measure of the clip's motion
    p0, p1 = metrics.smooth_pops(original, jumps), metrics.smooth_pops(edited, jumps)
    if p0.max <= 0 or p1.max <= ACCEL_WARN * p0.max:
        return []
    frames = np.flatnonzero(p1.per_frame > ACCEL_WARN * p0.max)
    where = _span(jumps)
    left_out = f" (the clip's own pose jumps, {where}, left out)" if len(jumps) else ""
    return [f"{_span(frames, 'move')} a joint faster than {ACCEL_WARN:g}x the clip's largest acceleration{left_out} "
            f"(up to {p1.max / p0.max:.1f}x: {p1.max:.0f} against {p0.max:.0f} m/s^2, at frame {p1.frame}); a "
            f"gentler stretch or curve{'' if refined else ', or --refine,'} softens it"]


def coverage_warnings(cov) -> list:
    """One-line warnings for an edit that covers little of its curve or runs past its end."""
    out = []
    if cov.covered < COVERAGE_WARN:
        out.append(f"the motion covers only {100 * cov.covered:.0f}% of the {cov.path_length:.1f} m curve "
                   f"(a longer clip, --timing time, or a shorter curve would cover it)")
    if cov.overshoot > OVERSHOOT_WARN:
        out.append(f"the motion runs {cov.overshoot:.1f} m past the end of the {cov.path_length:.1f} m curve, "
                   f"straight on along its end tangent (trim the clip, or --timing time)")
    return out


def _edit_with_constraints(f, new, args):
    from .edit import apply_path
    if args.no_constraints:
        return apply_path(f, new, timing=args.timing, offset=args.offset), None
    from .constraints import edit_targets, footplants_for, load_footplants
    from .edit import edit_transform
    from .solve import ConstraintSolver, edit_with_constraints
    from .spacetime import SpacetimeRefiner
    fp = load_footplants(args.plants, f.motion) if args.plants else footplants_for(f.motion, args.input)
    solver = ConstraintSolver(max_crouch=args.max_crouch, max_stretch=args.max_stretch,
                              calm=None if args.calm == 0 else args.calm)
    r = edit_with_constraints(f, new, timing=args.timing, offset=args.offset, instant=args.plant_time, footplants=fp,
                              solver=solver)
    if r.stretch:
        print(f"motiongraph: warning: {r.stretch.describe()} (the pelvis is at its --max-crouch; "
              "--max-stretch caps the stretch)", file=sys.stderr)
    if r.reach:
        print(f"motiongraph: warning: {r.reach.describe()} (--max-crouch)", file=sys.stderr)
    elif r.crouch:
        print(f"motiongraph: warning: {r.crouch.describe()}; the stride is longer than the legs allow standing "
              "tall (a shorter path in --timing time, or --max-crouch to cap it)", file=sys.stderr)
    if args.refine:
        tr = edit_transform(f, new, timing=args.timing, offset=args.offset)
        refined = SpacetimeRefiner().refine(r, joints=fp.joints,
                                            targets=edit_targets(f.motion, fp, tr, instant=args.plant_time),
                                            reference=apply_path(f, new, timing=args.timing, offset=args.offset))
        return refined.motion, r
    return r.motion, r


def cmd_plants(args) -> int:
    from .constraints import detect_footplants, runs, save_footplants
    m = _read(args.input, args)
    fp = detect_footplants(m)
    beside = Path(args.input).with_suffix(".plants.json")
    out = _out_path(args.out) if args.out else beside
    save_footplants(fp, out, skeleton=m.skeleton)
    plants = fp.plants()
    slides = sum(len(runs(fp.sliding[:, f])) for f in range(len(fp.joints)))
    same = out.resolve() == beside.resolve()
    use = ("edit it and 'motiongraph edit' uses it for this clip" if same
           else f"edit it and give it to 'motiongraph edit {args.input} --plants {out}'")
    print(f"wrote {out}: {len(plants)} footplants "
          f"({sum(p.leg == 'left' for p in plants)} left, {sum(p.leg == 'right' for p in plants)} right)"
          f"{f', {slides} sliding toe contacts' if slides else ''}; {use}")
    return 0


def _add_svg_scale(s):
    s.add_argument("--svg-scale", type=float, default=None, metavar="METRES_PER_UNIT",
                   help="for an SVG --path: metres per user unit (default: the document's own units "
                   "where it states them, else 1 cm per unit)")


def _register_path_commands(sub):
    s = sub.add_parser("path", help="write the fitted path of a clip as JSON")
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.add_argument("--knots", type=int, default=None, help="knot intervals (default: one per 1.5 m)")
    _add_read_options(s)
    s.set_defaults(func=cmd_path)

    s = sub.add_parser("edit", help="put a clip on a new path (Gleicher 2001)")
    s.add_argument("input")
    s.add_argument("--path", default=None, help="curve file (JSON/CSV) or spec, e.g. arc:radius=5,angle=90")
    s.add_argument("--straighten", action="store_true", help="straighten the clip's own path")
    _add_svg_scale(s)
    s.add_argument("--max-crouch", type=float, default=0.2, metavar="METRES",
                   help="lower the pelvis at most this much to reach a plant (default 0.2); "
                   "plants that need more are missed, with a warning naming the frames")
    s.add_argument("--max-stretch", type=float, default=0.03, metavar="SHARE",
                   help="the last resort past --max-crouch: lengthen thigh and shin by at most this "
                   "share (default 0.03, 3%%; 0 never; at most 0.25), written as the joints' translation; "
                   "warned with the frames")
    s.add_argument("--out", required=True)
    s.add_argument("--timing", choices=["arclength", "time"], default="arclength")
    s.add_argument("--offset", type=float, default=0.0, help="slide the motion along the path, metres")
    s.add_argument("--knots", type=int, default=None)
    s.add_argument("--units", choices=["m", "cm", "mm", "in", "cmu"], default=None)
    s.add_argument("--no-constraints", action="store_true", help="the raw edit, footplants not cleaned")
    s.add_argument("--plant-time", choices=["begin", "middle", "end"], default="middle",
                   help="the instant of each footplant whose path transform moves it")
    s.add_argument("--plants", default=None, metavar="FILE",
                   help="footplants from this file (written by 'motiongraph plants', corrected by hand; "
                   "default: CLIP.plants.json beside the clip if there is one, else found in the motion)")
    s.add_argument("--refine", action="store_true",
                   help="spacetime refinement after the per-frame solve (smoother legs, slower)")
    s.add_argument("--calm", type=float, default=1.4, metavar="FACTOR",
                   help="refine the legs locally where the per-frame solve makes a knee, ankle or toe faster "
                   "than FACTOR times the clip's largest acceleration (default 1.4; 0 never)")
    _add_read_options(s)
    s.set_defaults(func=cmd_edit)

    s = sub.add_parser("plants", help="detect footplants and write them for correction by hand")
    s.add_argument("input")
    s.add_argument("--out", default=None, help="default: next to the clip, CLIP.plants.json")
    _add_read_options(s)
    s.set_defaults(func=cmd_plants)


def _parse_categories(text):
    if text is None:
        return None
    cats = [c.strip() for c in text.split(",") if c.strip()]
    if not cats:
        raise _UsageError("motiongraph: --categories needs at least one name")
    return cats


def _build_progress():
    """A progress line on stderr for library builds (clips read, then clip pairs searched,
    with frames and an estimate of the time left), only where stderr is a terminal."""
    if not sys.stderr.isatty():
        return None, lambda: None
    t0 = {"searching": None}

    def show(stage, done, total, frames):
        if stage == "reading":
            msg = f"reading clips {done + 1}/{total}"
        else:
            if t0["searching"] is None:
                t0["searching"] = time.perf_counter()
            el = time.perf_counter() - t0["searching"]
            left = el * (total - done) / max(done, 1)
            msg = f"transition search: {done}/{total} blocks over {frames} frames, about {left:.0f} s left"
        sys.stderr.write("\r  " + msg + " " * 8)
        sys.stderr.flush()
    return show, lambda: (sys.stderr.write("\r" + " " * 90 + "\r"), sys.stderr.flush())


def _check_workers(command: str, workers) -> None:
    """A local cluster of at most four worker processes a core (999 workers on two cores
    hung the machine starting them)."""
    if workers is None:
        return
    import os
    most = max(1, 4 * (os.cpu_count() or 1))
    if not 1 <= workers <= most:
        raise _UsageError(f"motiongraph {command}: --workers must be 1 to {most} (four a core here), got {workers}")


def cmd_library_build(args) -> int:
    from .library import DEFAULT_CATEGORIES, LibraryBuilder, load_or_build
    cats = _parse_categories(args.categories) or list(DEFAULT_CATEGORIES)
    if args.scheduler and args.workers:
        raise _UsageError("motiongraph library build: give --scheduler or --workers, not both")
    _check_workers("library build", args.workers)
    legs = _legs_option(args, "library build")
    show, done = _build_progress()
    try:
        builder = LibraryBuilder(fps=args.fps, mirror=args.mirror, categories=cats, legs=legs or None)
        lib, rebuilt = load_or_build(args.out, args.sources or None, builder=builder, force=args.force,
                                     scheduler=args.scheduler, workers=args.workers, search=args.search,
                                     progress=show)
    finally:
        done()
    info = lib.info()
    for row in info.get("clips_report") or []:
        name = Path(row["file"]).name
        if row.get("kept"):
            print(f"  kept     {row.get('category', '?'):10s} {name}: {row.get('why', '')}")
        else:
            print(f"  dropped  {row.get('category', '-'):10s} {name}: {row.get('why', '')}")
    verb = "built" if rebuilt else "up to date:"
    print(f"{verb} {args.out}: {info['clips']} clips, {info['frames']} frames ({info['seconds']:.1f} s), "
          f"{info['transitions']} transitions; kept after pruning {info['frames_kept']} frames in "
          f"{info['nodes_kept']} nodes, {info['cyclic_loops_kept']} cyclic loops")
    how = (lib.params.get("search") or {})
    if how and rebuilt:
        print(f"  transition search: {how.get('method')} ({how.get('why')})")
    return 0


def cmd_library_info(args) -> int:
    from .library import load
    lib = load(args.dir)
    info = lib.info()
    if args.graph:
        out = lib.write_graph(_out_path(args.graph))
        print(f"wrote {out}: {info['nodes']} clip segments ({info['nodes_kept']} kept), {info['transitions']} "
              f"transitions ({info['transitions_kept']} kept)", file=sys.stderr)
    if args.json:
        print(json.dumps(info, indent=1, default=str))
    else:
        for key in ("clips", "frames", "seconds", "fps", "joints", "categories", "transitions", "nodes",
                    "nodes_kept", "frames_kept", "transitions_kept", "cyclic_loops", "cyclic_loops_kept",
                    "frames_kept_by_style"):
            print(f"{key:18s} {info[key]}")
        p = info["params"]
        print(f"{'parameters':18s} fps {p['fps']:g}, mirror {p['mirror']}, window {p['window']} frames, "
              f"threshold {p['threshold_used']:.4f} m RMS")
    return 0


def _library_for(args):
    from .library import cached, load
    if args.library:
        return load(args.library)
    lib, how = cached()
    if how.startswith("built, not cached"):
        print(f"motiongraph: warning: the default library was {how}; every run builds it again "
              "(MOTIONGRAPH_CACHE names another cache folder)", file=sys.stderr)
    elif how.startswith("rebuilt"):
        print(f"motiongraph: warning: the default library was {how}", file=sys.stderr)
    return lib


def _progress_line(curve):
    """A progress line on stderr for long curves, only where stderr is a terminal."""
    if curve.length < 200 or not sys.stderr.isatty():
        return None, lambda: None
    t0 = time.perf_counter()

    def show(done, total):
        frac = done / max(total, 1e-9)
        eta = (time.perf_counter() - t0) * (1 - frac) / max(frac, 1e-3)
        left = f", about {eta:.0f} s left" if frac >= 0.02 else ""
        sys.stderr.write(f"\r  planning {100 * frac:3.0f}% ({done:.0f} of {total:.0f} m){left}      ")
        sys.stderr.flush()
    return show, lambda: (sys.stderr.write("\r" + " " * 70 + "\r"), sys.stderr.flush())


def _synth_run(library, curve, out, *, seed, categories, units, report_path=None, picture=None, **synth_options):
    from . import bvh
    from .synth import synthesize
    show, done = _progress_line(curve)
    try:
        motion, report = synthesize(library, curve, seed=seed, categories=categories, progress=show, **synth_options)
    finally:
        done()
    bvh.write(motion, out, units=units)
    if report_path is not None:
        from .util import atomic_write_text
        atomic_write_text(report_path, json.dumps(report, indent=1) + "\n")
    if picture is not None:
        from . import viz
        if viz.available():
            viz.render_png(motion, picture, target=curve, title=f"{curve.length:.0f} m target, "
                           f"{report['seconds']:.0f} s of motion")
        else:
            picture = None
    return motion, report, picture


def cmd_synth(args) -> int:
    from .curves import load_curve
    out = _out_path(args.out)
    report = _out_path(args.report) if args.report else None
    curve = load_curve(args.path, svg_scale=args.svg_scale)
    library = _library_for(args)
    import math
    facing = {k: math.radians(v) for k, v in (("start_facing", args.start_facing), ("end_facing", args.end_facing))
              if v is not None}
    if args.style:
        facing["styles"] = _parse_categories(args.style)
    _, rep, _ = _synth_run(library, curve, out, seed=args.seed, categories=_parse_categories(args.category),
                           units=args.units, report_path=report, planner=args.planner, raw=args.raw, **facing)
    d = rep["path_deviation_m"]
    what = "as planned (no path edit)" if args.raw else "path-edited onto the curve"
    print(f"wrote {out}: {rep['frames']} frames ({rep['seconds']:.1f} s) along {rep['target_length_m']:.1f} m, "
          f"{what}; deviation {100 * d['mean']:.1f} cm mean, {100 * d['p95']:.1f} cm p95, end gap "
          f"{100 * rep['end_gap_m']:.0f} cm; footplant drift {rep['footplant_drift_cm']['mean']:.2f} cm mean; "
          f"{rep['time_s']['total']:.2f} s")
    print(_plan_line(rep))
    _warn(rep["warnings"])
    return 0


def _plan_line(rep) -> str:
    p = rep["plan"]
    agree = "n/a" if p["turn_agreement"] is None else f"{100 * p['turn_agreement']:.0f}%"
    return (f"  plan ({p['planner']} planner, before the path edit): turns with the curve on {agree} of its "
            f"clear turns, residual bend {p['bend_deg_per_m']:.1f} deg/m (curve {p['target_turning_deg_per_m']:.1f}), "
            f"shape deviation {100 * p['shape_deviation_m']['mean']:.1f} cm, deviation "
            f"{100 * p['deviation_m']['mean']:.0f} cm mean")


DEMO_CURVE = "wander:length=60,seed=7"


def cmd_demo(args) -> int:
    from .curves import load_curve
    from .library import cached
    folder = make_folder(args.out)
    curve = load_curve(args.path)
    print("loading the shipped library (built and cached on first use) ...")
    library, how = cached()
    info = library.info()
    print(f"  {how}: {info['clips']} clips, {info['frames']} frames, {info['transitions']} transitions, "
          f"{info['frames_kept']} frames in the pruned graph")
    print(f"synthesising along {args.path} ({curve.length:.1f} m) ...")
    out = folder / "demo.bvh"
    motion, rep, pic = _synth_run(library, curve, out, seed=args.seed, categories=None, units=None,
                                  report_path=folder / "report.json", picture=folder / "demo.png")
    from . import viz
    viz.write_viewer(motion, folder / "demo.html", target=curve)
    d = rep["path_deviation_m"]
    p = rep["plan"]
    if p["planner"] == "gait":
        print(f"  {rep['frames']} frames ({rep['seconds']:.1f} s of motion): {p['steps']} steps from "
              f"{len(rep['clips_used'])} captured walks and turns, turning rates {p['turning_range_deg_per_m'][0]:g} "
              f"to {p['turning_range_deg_per_m'][1]:g} deg/m")
    else:
        print(f"  {rep['frames']} frames ({rep['seconds']:.1f} s of motion) from {len(rep['clips_used'])} clips, "
              f"{len(rep['transitions'])} transitions ({rep['cyclic_repeats']} cyclic repeats)")
    print(_plan_line(rep))
    print(f"  path deviation {100 * d['mean']:.1f} cm mean, {100 * d['p95']:.1f} cm p95, "
          f"coverage {100 * d['coverage']:.1f}%, end gap {100 * rep['end_gap_m']:.0f} cm")
    print(f"  footplant drift {rep['footplant_drift_cm']['mean']:.2f} cm mean, "
          f"{rep['footplant_drift_cm']['p95']:.2f} cm p95; largest joint acceleration {rep['max_accel_m_s2']:.0f} m/s^2")
    print(f"  {rep['time_s']['total']:.2f} s ({rep['output_fps_per_s']:.0f} output frames per second)")
    print(f"wrote {out}, {folder / 'report.json'}, {folder / 'demo.html'} (open in a browser)"
          + (f", {pic}" if pic else " (pip install 'motiongraph[viz]' for a picture)"))
    _warn(rep["warnings"])
    return 0


def _warn_if_feet_unknown(m) -> None:
    """A warning where the legs are not found: a picture without footplants."""
    from .errors import SkeletonError
    try:
        m.skeleton.legs
    except SkeletonError:
        _warn(["the feet are not found from the joint names, so no footplants are drawn (name the legs "
               "with --left-leg/--right-leg HIP,KNEE,ANKLE,TOE)"])


def cmd_render(args) -> int:
    from . import viz
    from .curves import load_curve
    out = _out_path(args.out)
    m = _read(args.input, args)
    _warn_if_feet_unknown(m)
    target = load_curve(args.path, svg_scale=args.svg_scale) if args.path else None
    suffix = out.suffix.lower()
    if suffix == ".png":
        viz.render_png(m, out, target=target, frames=args.frames)
    elif suffix in (".gif", ".mp4"):
        viz.render_gif(m, out, target=target, max_seconds=args.seconds)
    else:
        raise MotionGraphError(f"render writes .png, .gif or .mp4, not {suffix or 'no extension'}")
    print(f"wrote {out}")
    return 0


def cmd_bench(args) -> int:
    from . import bench
    from .library import LibraryBuilder, load
    lib = load(args.library) if args.library else LibraryBuilder().build(args.sources or None)
    trans = bench.read_transition_csv(lib, args.transitions) if args.transitions else None
    result = bench.run(lib, transitions=trans, quick=args.quick)
    files = bench.write_report(result, args.out)
    s = result["summary"]
    print(f"{len(result['transitions'])} transitions, {len(bench.METHODS)} methods")
    print(f"{'method':18s} {'drift cm':>9s} {'accel/p99':>10s} {'root dv':>8s} {'L2Q':>7s} {'L2P':>7s} {'ms/trans':>9s}")
    for name in bench.METHODS:
        r = s[name]
        print(f"{name:18s} {r['drift_mean_cm']:9.3f} {r['accel_over_p99']:10.3f} {r['root_dv_m_s']:8.3f} "
              f"{r['l2q']:7.3f} {r['l2p']:7.3f} {r['ms_per_transition']:9.2f}")
    print(f"wrote {files['report']}, {files['json']}" + "".join(f", {p}" for p in files["plots"]))
    return 0


def cmd_view(args) -> int:
    from . import viz
    from .curves import load_curve
    out = _out_path(args.out)
    m = _read(args.input, args)
    _warn_if_feet_unknown(m)
    target = load_curve(args.path, svg_scale=args.svg_scale) if args.path else None
    viz.write_viewer(m, out, target=target)
    print(f"wrote {out}: open it in any browser (works offline)")
    return 0


def cmd_studio(args) -> int:
    from .studio import Studio, serve
    if not 0 <= args.port <= 65535:
        raise _UsageError(f"motiongraph studio: --port must be 0 to 65535, got {args.port}")
    for c in args.clips:
        if not Path(c).is_file():
            raise MotionGraphError(f"{c}: no such clip")
    if args.host not in ("127.0.0.1", "localhost", "::1") and not args.allow_remote:
        raise _UsageError("motiongraph studio: binding to another interface needs --allow-remote")
    library = None
    if args.library:
        from .library import load
        library = load(args.library)
    roots = list(args.folder or [])
    for r in roots:
        if not Path(r).is_dir():
            raise MotionGraphError(f"{r}: not a folder")
    out = args.out or (roots[0] if roots else (str(Path(args.clips[0]).parent) if args.clips else "."))
    make_folder(out)
    studio = Studio(args.clips, roots=roots, out_dir=out, library=library)
    try:
        serve(studio, host=args.host, port=args.port, open_browser=not args.no_browser)
    except OSError as e:
        raise MotionGraphError(f"cannot serve on {args.host}:{args.port}: {e.strerror or e}") from None
    return 0


def cmd_cache(args) -> int:
    import shutil
    from .resources import cache_dir
    root = cache_dir()
    libs = sorted((root / "libraries").glob("*/library.json")) if (root / "libraries").is_dir() else []
    if args.action == "info":
        total = sum(f.stat().st_size for f in root.rglob("*") if f.is_file()) if root.is_dir() else 0
        print(f"cache {root}: {len(libs)} libraries, {total / 2 ** 20:.1f} MiB "
              "(MOTIONGRAPH_CACHE moves it; 'motiongraph cache clear' empties it)")
        for f in libs:
            try:
                meta = json.loads(f.read_text())
                print(f"  {f.parent.name}  {len(meta.get('clips', []))} clips, built {meta.get('built', '?')}")
            except (OSError, ValueError):
                print(f"  {f.parent.name}  unreadable (rebuilt on next use)")
        return 0
    if (root / "libraries").is_dir():
        shutil.rmtree(root / "libraries")
    (root / "hashes.json").unlink(missing_ok=True)      # the input files' hashes by stat stamp
    print(f"cleared {len(libs)} cached libraries from {root}")
    return 0


def cmd_synth_batch(args) -> int:
    from .batch import jobs_for, parse_seeds, run_batch, write_manifest
    if args.scheduler and args.workers:
        raise _UsageError("motiongraph synth-batch: give --scheduler or --workers, not both")
    _check_workers("synth-batch", args.workers)
    jobs = jobs_for(args.curves, parse_seeds(args.seeds))
    if args.library:
        from .library import read_meta
        read_meta(args.library)                 # a bad library is refused before any work
    out = make_folder(args.out)
    where = (f"on the Dask scheduler {args.scheduler}" if args.scheduler else
             f"on {args.workers} Dask workers" if args.workers else "in this process")
    print(f"synthesising {len(jobs)} outputs ({len(jobs) // len(parse_seeds(args.seeds))} curves x "
          f"{len(parse_seeds(args.seeds))} seeds) {where} into {out}")
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def show(done, total):      # a live line on a terminal; elsewhere a line at every tenth
        el = time.perf_counter() - t0
        eta = el * (total - done) / max(done, 1)
        line = f"  {done}/{total} done, {el:.0f} s, about {eta:.0f} s left"
        if tty:
            sys.stderr.write("\r" + line + "   ")
            sys.stderr.flush()
        elif done == total or done % max(1, total // 10) == 0:
            print(line, file=sys.stderr)
    options = {"planner": args.planner, "svg_scale": args.svg_scale}
    try:
        rows = run_batch(jobs, out, library=args.library, options=options, workers=args.workers,
                         scheduler=args.scheduler, progress=show)
    finally:
        if tty:
            sys.stderr.write("\n")
    manifest = write_manifest(rows, out / "manifest.csv")
    bad = [r for r in rows if r.get("status") != "ok"]
    ok = len(rows) - len(bad)
    print(f"wrote {ok} walks and {manifest} in {time.perf_counter() - t0:.1f} s")
    if bad:
        print(f"motiongraph: error: {len(bad)} of {len(rows)} failed, first {bad[0]['name']}: {bad[0]['error']} "
              f"(all in {manifest.name})", file=sys.stderr)
        return 2
    return 0


def cmd_blender_addon(args) -> int:
    from .addon import ADDON_MODULE, write_addon
    out = write_addon(_out_path(args.out))
    print(f"wrote {out}: the Blender add-on '{ADDON_MODULE}'. In Blender: Edit > Preferences > Add-ons > "
          "Install, choose this file, enable it; then View3D > Sidebar > Motiongraph. It runs this motiongraph "
          "(set MOTIONGRAPH_EXE or the add-on's preferences if 'motiongraph' is not on Blender's PATH).")
    return 0


def _register_graph_commands(sub):
    lib = sub.add_parser("library", help="build or describe a clip library (motion graph)")
    lsub = lib.add_subparsers(dest="library_command", parser_class=_Parser)
    lsub.required = True
    s = lsub.add_parser("build", help="build a library from BVH files or folders (default: the shipped one)")
    s.add_argument("sources", nargs="*")
    s.add_argument("--out", required=True)
    s.add_argument("--fps", type=float, default=30.0)
    s.add_argument("--mirror", action="store_true", help="add mirrored copies (left turns become right turns)")
    s.add_argument("--categories", default=None, help="comma list, default walk,turn-left,turn-right")
    s.add_argument("--force", action="store_true", help="rebuild even if the saved library is up to date")
    s.add_argument("--scheduler", default=None, help="address of a Dask scheduler to run the search on")
    s.add_argument("--workers", type=int, default=None, help="start a local Dask cluster of N worker processes")
    s.add_argument("--search", choices=["auto", "exhaustive", "candidates"], default="auto",
                   help="transition search: every window pair, or nearest neighbours of pose features "
                   "(scikit-learn); auto picks by the library's size and how alike its windows are")
    for side in ("left", "right"):
        s.add_argument(f"--{side}-leg", metavar="HIP,KNEE,ANKLE,TOE", default=None,
                       help=f"every clip's {side} leg joints by name (default: found from the joint names)")
    s.set_defaults(func=cmd_library_build)
    s = lsub.add_parser("info", help="describe a saved library")
    s.add_argument("dir")
    s.add_argument("--json", action="store_true")
    s.add_argument("--graph", metavar="OUT.graphml", default=None,
                   help="also write the motion graph as GraphML (Gephi, yEd, Cytoscape, networkx): every clip "
                   "segment and transition, marked kept where synthesis walks")
    s.set_defaults(func=cmd_library_info)

    s = sub.add_parser("cache", help="the cache of built libraries: info, or clear it")
    s.add_argument("action", choices=["info", "clear"])
    s.set_defaults(func=cmd_cache)

    s = sub.add_parser("synth", help="synthesise motion along a target curve")
    s.add_argument("--path", required=True, help="curve file (JSON/CSV) or spec, e.g. circle:radius=5")
    s.add_argument("--out", required=True)
    s.add_argument("--library", default=None, help="a library built with 'motiongraph library build' "
                   "(default: the shipped one, built once and cached; see 'motiongraph cache info')")
    s.add_argument("--category", default=None, help="comma list of clip categories the walk may use")
    s.add_argument("--style", default=None, help="comma list of clip styles (e.g. giant, chimpira)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--report", default=None, help="write a JSON report here")
    s.add_argument("--units", choices=["m", "cm"], default=None, help="units of the BVH (default: the library's)")
    s.add_argument("--start-facing", type=float, default=None, metavar="DEG",
                   help="heading the body faces at the start (degrees, 0 = +Z, positive to the left)")
    s.add_argument("--end-facing", type=float, default=None, metavar="DEG", help="heading faced at the end")
    _add_svg_scale(s)
    s.add_argument("--planner", choices=["auto", "gait", "graph"], default="auto",
                   help="gait: a turning rate per gait cycle (walks and turns of one style); graph: transitions "
                   "of the motion graph; auto (default): gait where the library can turn both ways")
    s.add_argument("--raw", action="store_true",
                   help="write the walk as planned: placed from the curve's start along its heading, seams "
                   "cleaned, no path edit (to lay over the curve and judge the planner)")
    s.set_defaults(func=cmd_synth)

    s = sub.add_parser("synth-batch", help="synthesise every curve of a folder (and many seeds), serially or on Dask")
    s.add_argument("curves", help="folder of curve files (.json, .csv, .svg)")
    s.add_argument("--out", required=True, help="folder for NAME_sSEED.bvh, NAME_sSEED.json and manifest.csv")
    s.add_argument("--seeds", default="0", help="seeds, e.g. 0-9 or 0,3,5-7 (default 0)")
    s.add_argument("--library", default=None, help="a saved library (default: the shipped one, cached)")
    s.add_argument("--planner", choices=["auto", "gait", "graph"], default="auto")
    s.add_argument("--workers", type=int, default=None, help="a local Dask cluster of N worker processes")
    s.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    _add_svg_scale(s)
    s.set_defaults(func=cmd_synth_batch)

    s = sub.add_parser("blender-addon", help="write the Blender add-on (walk along a curve drawn in Blender)")
    s.add_argument("--out", default="motiongraph_blender.zip", help="zip to write (default motiongraph_blender.zip)")
    s.set_defaults(func=cmd_blender_addon)

    s = sub.add_parser("demo", help="synthesise a long walk on the shipped library and report on it")
    s.add_argument("--out", default="motiongraph-demo", help="output folder (default ./motiongraph-demo)")
    s.add_argument("--path", default=DEMO_CURVE, help=f"curve (default {DEMO_CURVE})")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=cmd_demo)

    s = sub.add_parser("bench", help="transition-quality benchmark: methods compared, Markdown + JSON + plots")
    s.add_argument("sources", nargs="*", help="BVH files or folders for the library (default: the shipped one)")
    s.add_argument("--library", default=None, help="a saved library instead of sources")
    s.add_argument("--transitions", default=None, help="CSV of clip,frame,clip,frame to benchmark")
    s.add_argument("--quick", action="store_true", help="fewer transitions and curves (under a minute)")
    s.add_argument("--out", default="motiongraph-bench")
    s.set_defaults(func=cmd_bench)

    s = sub.add_parser("studio", help="interactive path editing in the browser (needs the studio extra)")
    s.add_argument("clips", nargs="*", help="BVH clips to edit (their folders become readable)")
    s.add_argument("--folder", action="append", help="another folder of clips (repeatable)")
    s.add_argument("--out", default=None, help="folder exports are saved into (default: the first folder)")
    s.add_argument("--library", default=None, help="a saved library for follow mode (default: the shipped one)")
    s.add_argument("--port", type=int, default=8765, help="default 8765; 0: a free port, chosen at start")
    s.add_argument("--host", default="127.0.0.1")
    s.add_argument("--allow-remote", action="store_true", help="allow binding to a non-loopback interface")
    s.add_argument("--no-browser", action="store_true")
    s.set_defaults(func=cmd_studio)

    s = sub.add_parser("view", help="write a self-contained HTML viewer of a clip")
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.add_argument("--path", default=None, help="a target curve to draw")
    _add_svg_scale(s)
    _add_read_options(s)
    s.set_defaults(func=cmd_view)

    s = sub.add_parser("render", help="draw a clip: top-down path and poses (.png) or an animation (.gif)")
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.add_argument("--path", default=None, help="a target curve to draw")
    _add_svg_scale(s)
    s.add_argument("--frames", type=int, default=8, help="poses in the strip")
    s.add_argument("--seconds", type=float, default=None, help="animate only the first SECONDS")
    _add_read_options(s)
    s.set_defaults(func=cmd_render)


_EXTRA_COMMANDS: list = [_register_path_commands, _register_graph_commands]


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except _UsageError as e:
        print(str(e), file=sys.stderr)
        return 2
    except MotionGraphError as e:
        print(f"motiongraph: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        name = f" {e.filename}" if getattr(e, "filename", None) else ""
        print(f"motiongraph: error:{name} {e.strerror or e}", file=sys.stderr)
        return 2
    except MemoryError:
        print("motiongraph: error: out of memory (a shorter curve, a lower frame rate or fewer clips needs less)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("motiongraph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
