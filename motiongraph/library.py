"""Clip libraries: one skeleton's clips at one frame rate, annotated and connected.

A :class:`Library` holds :class:`Clip` s (motion resampled to the library's fps, 30 by
default; footplants; category and style; optionally mirrored copies, which turn left
turns into right turns) and the transitions found between them
(:mod:`motiongraph.graph`). :class:`LibraryBuilder` makes one from BVH files or folders (the
shipped library by default); :func:`save` / :func:`load` keep it as compact arrays
(``arrays.npz``, no pickle) plus JSON metadata (``library.json``) recording a hash of
the inputs and parameters, so a rebuild with nothing changed is instant, a changed clip
is noticed, and a corrupted or truncated library is detected (checksum) and never
half-loaded.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
import zipfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import bvh
from .constraints import Footplants, footplants_for
from .errors import LibraryError, MotionGraphError, SkeletonError
from .graph import Transition, build_graph, find_transitions, prune, relative_threshold, window_features
from .memo import memo
from .motion import Motion, Units
from .resources import cache_dir, shipped_library_dir, shipped_manifest
from .skeleton import Skeleton
from .util import MAX_TEXT_BYTES, atomic_write_bytes, atomic_write_chunks, atomic_write_text, make_folder, read_regular

__all__ = ["Clip", "Library", "LibraryBuilder", "build_params", "from_clips", "save", "load", "load_or_build", "collect_sources",
           "cache_dir", "cached", "save_family", "load_family", "DEFAULT_CATEGORIES", "FORMAT_VERSION"]

FORMAT_VERSION = 2  # 2: library.json carries a checksum of itself
DEFAULT_CATEGORIES = ("walk", "turn-left", "turn-right")
_MIRROR_CATEGORY = {"turn-left": "turn-right", "turn-right": "turn-left"}


@dataclass(frozen=True, eq=False)
class Clip:
    """One clip of a library: its motion at the library's fps and its annotations.

    ``role`` is ``"graph"`` (searched for transitions, part of the motion graph) or
    ``"family"`` (material for the gait family only: further takes of walks and turns that
    give the steering planner turning rates, left out of the quadratic transition search).
    """

    name: str
    motion: Motion
    footplants: Footplants
    category: str = "unknown"
    style: str = ""
    source: str = ""
    mirrored: bool = False
    role: str = "graph"

    @property
    def num_frames(self) -> int:
        return self.motion.num_frames


@dataclass(frozen=True, eq=False)
class Library:
    """Clips of one skeleton at one fps, the transitions among them and the build parameters."""

    skeleton: Skeleton
    fps: float
    clips: tuple
    transitions: tuple
    params: dict
    key: str = ""

    @property
    def window(self) -> int:
        return int(self.params["window"])

    def graph(self, categories=None, styles=None):
        """The pruned motion graph (largest strongly connected component) of the clips whose
        category is in ``categories`` and style in ``styles`` (all by default); cached."""
        key = ("graph", tuple(sorted(categories)) if categories else None, tuple(sorted(styles)) if styles else None)
        derived = memo(self)
        if key not in derived:
            derived[key] = prune(self.full_graph(), set(categories) if categories else None,
                                 set(styles) if styles else None)
        return derived[key]

    def full_graph(self):
        """The whole motion graph, every clip, before pruning (:func:`motiongraph.graph.build_graph`);
        cached."""
        derived = memo(self)
        if ("full", None) not in derived:
            derived[("full", None)] = build_graph(
                [c.num_frames for c in self.clips], self.transitions, self.window,
                categories=[c.category for c in self.clips], styles=[c.style for c in self.clips])
        return derived[("full", None)]

    def family(self, style: str | None = None, categories=None):
        """The gait family (:mod:`motiongraph.gait`) of this library's walking clips of one
        ``style`` (default: the walking style with the most frames), or None when the clips
        have no regular gait cycles; cached. Where mirrored clips may not be mixed with the
        originals, it holds the original clips only."""
        from .gait import WALKING_CATEGORIES, family_from_clips
        cats = tuple(c for c in WALKING_CATEGORIES if not categories or c in set(categories))
        key = ("family", style, cats)
        derived = memo(self)
        if key not in derived:
            # where mirrored clips may not be blended with the originals (asymmetric rest
            # frames), the family is made of the original clips only
            mix = bool(self.params.get("mirror_mixing", True))
            try:
                derived[key] = family_from_clips(self.clips, style=style, categories=cats,
                                                 mirrored=None if mix else False) if cats else None
            except MotionGraphError:
                derived[key] = None
        return derived[key]

    @property
    def styles(self) -> list:
        return sorted({c.style for c in self.clips})

    @property
    def categories(self) -> list:
        return sorted({c.category for c in self.clips})

    def graph_for_export(self):
        """The whole motion graph (every clip, before pruning) with plain attributes, for
        tools outside Python: nodes ``"INDEX:CLIP:START-STOP"`` (frames ``START <= f < STOP``) with
        ``clip`` (its name), ``clip_index``, ``start``, ``stop``, ``seconds``, ``category``,
        ``style`` and ``kept`` (in the pruned graph synthesis walks, its largest strongly
        connected component); edges with ``kind`` (``continue`` or ``transition``),
        ``cost_m`` (the transition's point-cloud distance, metres RMS; 0 to continue),
        ``blend_frames``, ``from_frame``/``to_frame`` (a transition's frames in its clips,
        -1 to continue) and ``kept``. A new ``networkx.DiGraph``; the library is unchanged."""
        import networkx as nx
        full, kept = self.full_graph(), self.graph()
        name = {n: f"{n[0]}:{self.clips[n[0]].name}:{n[1]}-{n[2]}" for n in full.nodes}   # unique however named
        out = nx.DiGraph(library_key=self.key, fps=float(self.fps), window_frames=int(self.window))
        for n in full.nodes:
            c = self.clips[n[0]]
            out.add_node(name[n], clip=c.name, clip_index=int(n[0]), start=int(n[1]), stop=int(n[2]),
                         seconds=round((n[2] - n[1]) / self.fps, 6), category=str(c.category),
                         style=str(c.style), kept=bool(n in kept))
        for u, v, d in full.edges(data=True):
            t = d.get("transition")
            out.add_edge(name[u], name[v], kind=str(d["kind"]), cost_m=float(d["cost"]),
                         blend_frames=int(d["blend"]), from_frame=-1 if t is None else int(t.i),
                         to_frame=-1 if t is None else int(t.j), kept=bool(kept.has_edge(u, v)))
        return out

    def write_graph(self, path) -> Path:
        """Write :meth:`graph_for_export` as GraphML (Gephi, yEd, Cytoscape and
        ``networkx.read_graphml`` open it), atomically; the path written."""
        import networkx as nx
        lines = nx.generate_graphml(self.graph_for_export())
        return atomic_write_chunks(path, ((line + "\n").encode("utf-8") for line in lines))

    def info(self) -> dict:
        G, full = self.graph(), self.full_graph()
        by_style = {s: sum(n[2] - n[1] for n in self.graph(styles=[s]).nodes) for s in self.styles}
        kept_frames = sum(n[2] - n[1] for n in G.nodes)
        loops = sum(1 for t in self.transitions if t.a == t.b and t.j < t.i)
        kept_loops = sum(1 for u, v, d in G.edges(data=True)
                         if d["kind"] == "transition" and d["transition"].a == d["transition"].b
                         and d["transition"].j < d["transition"].i)
        frames = sum(c.num_frames for c in self.clips)
        fam = self.family()
        return {
            "clips": len(self.clips), "graph_clips": sum(c.role != "family" for c in self.clips),
            "family_clips": sum(c.role == "family" for c in self.clips),
            "gait_family": None if fam is None else {
                "style": fam.style, "cycles": fam.num_cycles,
                "turning_deg_per_m": [round(float(np.degrees(fam.step_rates.min())), 1),
                                      round(float(np.degrees(fam.step_rates.max())), 1)]},
            "frames": frames, "seconds": round(frames / self.fps, 2),
            "fps": self.fps, "joints": self.skeleton.num_joints,
            "categories": self.categories,
            "transitions": len(self.transitions), "nodes": full.number_of_nodes(),
            "nodes_kept": G.number_of_nodes(), "frames_kept": kept_frames,
            "transitions_kept": sum(1 for *_, d in G.edges(data=True) if d["kind"] == "transition"),
            "cyclic_loops": loops, "cyclic_loops_kept": kept_loops,
            "styles": self.styles, "frames_kept_by_style": by_style,
            "clips_report": self.params.get("clips_report", []),
            "params": {k: v for k, v in self.params.items() if k != "clips_report"}, "key": self.key,
        }


def expect_library(obj, what: str = "library") -> None:
    """``obj`` is a :class:`Library`, else a one-line error naming ``what``."""
    if not isinstance(obj, Library):
        raise LibraryError(f"{what}: expected a motiongraph Library (library.cached()[0], LibraryBuilder().build(), "
                           f"library.load(folder)), got {type(obj).__name__}")


# -- sources -------------------------------------------------------------------

def _manifest_entries(folder: Path) -> dict:
    """A folder's manifest: ``manifest.json`` (the shipped format: ``{"clips": [{"file",
    "category", "style", "frames": [start, stop], "joint_map": {part: joint name}}]}``, the
    joint map optional, :mod:`motiongraph.jointmap`) or ``manifest.csv`` (columns file,
    category, style and optionally start, stop), by resolved file path."""
    listed = {}
    man = folder / "manifest.json"
    if man.is_file():
        try:
            for c in json.loads(read_regular(man, MAX_TEXT_BYTES, "manifest", LibraryError))["clips"]:
                listed[(folder / c["file"]).resolve()] = c
        except LibraryError:
            raise
        except (ValueError, KeyError, TypeError, RecursionError, OSError) as e:
            raise LibraryError(f"{man}: unreadable manifest ({str(e)[:80]})") from None
    man = folder / "manifest.csv"
    if man.is_file():
        import csv
        try:
            rows = list(csv.DictReader(read_regular(man, MAX_TEXT_BYTES, "manifest", LibraryError)
                                       .decode("utf-8", "replace").splitlines()))
            for r in rows:
                c = {"file": r["file"].strip(), "category": (r.get("category") or "").strip() or "auto",
                     "style": (r.get("style") or "").strip()}
                if (r.get("start") or "").strip() or (r.get("stop") or "").strip():
                    c["frames"] = [int(r.get("start") or 0), int(r["stop"]) if (r.get("stop") or "").strip() else None]
                listed[(folder / c["file"]).resolve()] = c
        except LibraryError:
            raise
        except (ValueError, KeyError, TypeError, AttributeError, OSError, csv.Error) as e:
            raise LibraryError(f"{man}: unreadable manifest ({str(e)[:80]})") from None
    return listed


def collect_sources(sources=None, *, categories=None) -> list[dict]:
    """BVH files with metadata: ``[{"path", "category", "style", "source", "role"}]``.

    ``sources`` are files or folders. A folder's manifest (:func:`_manifest_entries`)
    gives categories, styles and frame ranges; any other clip has category ``"auto"``: it
    is classified from its motion when the library is built (:mod:`motiongraph.classify`;
    the file name is only a hint). With no sources, the shipped library's Bandai Namco clips
    (one skeleton). Clips of a category outside ``categories`` are dropped at build time.
    """
    from .classify import style_from_name
    if isinstance(sources, (str, os.PathLike)):
        sources = [sources]                      # one file or folder
    elif sources is not None:
        try:
            sources = list(sources)
        except TypeError:
            raise LibraryError(f"sources: expected BVH files or folders (a path or a list of them), got "
                               f"{type(sources).__name__}") from None
    entries = []
    if not sources:
        root = shipped_library_dir()
        for c in shipped_manifest()["clips"]:
            if c["source"] == "bandai-namco":
                entries.append({"path": root / c["file"], "category": c["category"], "style": c["style"],
                                "source": c["source"], "role": c.get("role", "graph")})
    else:
        for src in sources:
            p = Path(src)
            if p.is_dir():
                listed = _manifest_entries(p)
                for f in sorted(p.rglob("*.bvh")):
                    c = listed.get(f.resolve())
                    e = {"path": f, "category": "auto", "style": style_from_name(f.stem), "source": p.name,
                         "role": "graph"}
                    if c:
                        e.update(category=c.get("category", "auto") or "auto",
                                 style=c.get("style", "") or style_from_name(f.stem),
                                 source=c.get("source", p.name), role=c.get("role", "graph"))
                        fr = c.get("frames")
                        if isinstance(fr, (list, tuple)):      # a range to keep; a number is a count
                            if len(fr) != 2 or not all(v is None or (isinstance(v, int) and v >= 0) for v in fr):
                                raise LibraryError(f"{p}: manifest frames of {f.name} must be [start, stop], "
                                                   f"got {str(fr)[:40]}")
                            e["frames"] = list(fr)
                        if c.get("joint_map"):
                            jm = c["joint_map"]
                            if not (isinstance(jm, dict) and all(isinstance(k, str) and isinstance(v, str)
                                                                 for k, v in jm.items())):
                                raise LibraryError(f"{p}: manifest joint_map of {f.name} must map part names to "
                                                   "joint names")
                            e["joint_map"] = dict(jm)
                    entries.append(e)
            elif p.is_file():
                entries.append({"path": p, "category": "auto", "style": style_from_name(p.stem), "source": p.parent.name,
                                "role": "graph"})
            else:
                raise LibraryError(f"{p}: no such file or folder")
    if not entries:
        raise LibraryError("no BVH files found in " + ", ".join(str(s) for s in sources) if sources
                           else "no clips to build a library from")
    if categories:
        entries = [e for e in entries if e["category"] == "auto" or e["category"] in set(categories)]
    if not entries:
        raise LibraryError(f"no clips to build a library from in categories {', '.join(categories)}")
    return entries


MAX_ARRAYS_BYTES = 16 << 30         # a saved library's arrays (a million frames is about 1 GiB)


def _file_hash(path: Path, limit: int = bvh.MAX_FILE_BYTES, known: dict | None = None) -> str:
    """The SHA-256 of a file's bytes. ``known``: a :class:`_HashIndex`'s table, from which a
    file whose device, inode, size, modification and change times are all unchanged since
    it was hashed is not read again (git's index does the same; a rewrite changes the
    change time, which no tool can set back; on Windows, where ``st_ctime`` is the creation
    time, a rewrite of the same size whose modification time is set back is not noticed);
    a file hashed within :data:`RACY_NS` of its last change is not recorded."""
    try:
        if known is not None:
            st = os.stat(path)
            stamp = [st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns]
            name = os.path.abspath(path)
            got = known.get(name)
            if isinstance(got, list) and len(got) == 6 and got[:5] == stamp and isinstance(got[5], str):
                return got[5]
        digest = hashlib.sha256(read_regular(path, limit, "BVH file", LibraryError)).hexdigest()
    except OSError as e:
        raise LibraryError(f"{path}: cannot read ({e.strerror or e})") from None
    # a file changed within the last seconds may change again within the stamps' resolution
    # (git's "racy" case): hashed again next time rather than trusted
    if known is not None and time.time_ns() - max(stamp[3], stamp[4]) > RACY_NS:
        known.pop(name, None)
        known[name] = stamp + [digest]        # last: the most recently hashed are the ones kept
    return digest


#: a file changed this recently (ns) when it is hashed is hashed again next time
RACY_NS = 2_000_000_000


class _HashIndex:
    """The input files' hashes by their stat stamps, kept in the cache folder
    (``hashes.json``) so a cached library's key is found without reading every clip again.
    Unreadable or malformed: started afresh; written atomically (the cache folder made if
    need be), at most :data:`MAX_INDEXED` files (the most recently hashed kept); a write that
    fails is skipped (the index only saves time)."""

    MAX_INDEXED = 20000

    def __init__(self, file: Path):
        self.file = Path(file)
        self.table: dict = {}
        try:
            got = json.loads(read_regular(self.file, MAX_TEXT_BYTES, "hashes.json"))
            if isinstance(got, dict) and got.get("format") == "motiongraph-hashes" and isinstance(got.get("files"), dict):
                self.table = got["files"]
        except (OSError, ValueError, RecursionError, MotionGraphError):
            pass
        self._before = dict(self.table)

    def save(self) -> None:
        if self.table == self._before:
            return
        files = dict(list(self.table.items())[-self.MAX_INDEXED:])
        try:
            make_folder(self.file.parent)
            atomic_write_text(self.file, json.dumps({"format": "motiongraph-hashes", "files": files}) + "\n")
        except (OSError, MotionGraphError):
            pass


def _key(entries, params, known: dict | None = None) -> str:
    h = hashlib.sha256()
    # "builder" names what a build does beyond its parameters (3: joint-map retargeting; 4: the
    # search from few-frame products, whose minima may differ from 3's at near-ties; 5: toe plants
    # trimmed where the toe rises; 6: toe plants keep a resting frame before an unresolved lift-off;
    # 7: clips that do not stand along Y left out; 8: short toe plants keep the frame they landed on)
    h.update(json.dumps({"format": FORMAT_VERSION, "builder": 8, "params": params}, sort_keys=True).encode())
    for e in entries:
        h.update(json.dumps([Path(e["path"]).name, e["category"], e["style"], e.get("role", "graph"),
                             e.get("frames"), e.get("joint_map")], sort_keys=True).encode())
        h.update(_file_hash(Path(e["path"]), known=known).encode())
        ann = Path(e["path"]).with_suffix(".plants.json")
        if ann.is_file():
            h.update(_file_hash(ann, MAX_TEXT_BYTES, known).encode())
    return h.hexdigest()


def _indexed_key(entries, params) -> str:
    """:func:`_key`, the input files' hashes taken from and kept in the cache folder's
    :class:`_HashIndex` (a file unchanged since it was hashed is not read again)."""
    index = _HashIndex(cache_dir() / "hashes.json")
    key = _key(entries, params, index.table)
    index.save()
    return key


# -- build -------------------------------------------------------------------------
def build_params(*, fps: float = 30.0, mirror: bool = False, categories=DEFAULT_CATEGORIES, window: float = 1 / 3,
                 threshold: float | None = None, threshold_factor: float = 2.5, separation: float = 0.5,
                 min_loop: float = 1.0, legs=None) -> dict:
    """The build parameters as a library records them (and hashes them into its key);
    the same defaults as :class:`LibraryBuilder`. Raises :class:`MotionGraphError` for a value out of
    its range (a NaN window or separation, a threshold that is not a positive distance)."""
    checks = (("fps", fps, False), ("window", window, False), ("threshold_factor", threshold_factor, False),
              ("separation", separation, True), ("min_loop", min_loop, True))
    if threshold is not None:
        checks += (("threshold", threshold, False),)
    for name, v, zero_ok in checks:
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise MotionGraphError(f"{name}: expected a number, got {v!r}") from None
        if not (np.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
            raise MotionGraphError(f"{name}: expected a finite value {'>= 0' if zero_ok else '> 0'}, got {v}")
    extra = {"mirror_reference": True} if mirror else {}   # mirrors made through a reference pose
    if legs is not None:            # the legs by name (left, right), where the names do not give them
        try:
            left, right = ([str(n) for n in leg] for leg in legs)
        except (TypeError, ValueError):
            raise MotionGraphError(f"legs: expected (left, right) lists of joint names, got {legs!r}") from None
        if len(left) != 4 or len(right) != 4:
            raise MotionGraphError("legs: each leg names 4 joints (hip, knee, ankle, toe)")
        extra["legs"] = [left, right]
    return {**extra, "fps": float(fps), "mirror": bool(mirror), "categories": sorted(categories) if categories else None,
            "window_s": float(window), "threshold": threshold, "threshold_factor": float(threshold_factor),
            "separation_s": float(separation), "min_loop_s": float(min_loop)}


def _clip_footplants(motion, clip_path=None) -> Footplants:
    """A library clip's footplants (its hand-corrected ones beside ``clip_path`` if any, else
    detected): contacts only, no sliding contacts, since the saved arrays hold the contacts
    alone (a loaded library then has the plants a fresh build has); synthesis and its
    cleanup use contacts only."""
    fp = footplants_for(motion, clip_path, min_slide=None)
    return fp.with_contacts(fp.contacts) if fp.sliding.any() else fp


@dataclass(frozen=True)
class LibraryBuilder:
    """Build clips into a library: its clips read, classified, retargeted onto one skeleton
    and resampled, their footplants, the motion graph's transitions and its pruning
    (:meth:`build`).

    Parameters
    ----------
    fps : frame rate every clip is resampled to.
    mirror : add a left/right mirrored copy of every clip.
    categories : keep only clips of these categories (None: all).
    window : transition window, seconds (k frames).
    threshold : RMS metres for a transition; default ``threshold_factor`` times the
        median best cyclic transition of the clips (relative to the library).
    threshold_factor : see ``threshold``.
    separation : seconds between kept local minima of a distance image.
    min_loop : seconds; within a clip, frames closer than this do not form transitions.
    legs : optional ``(left, right)``, each the names of hip, knee, ankle and toe, for clips
        whose joint names do not give the legs (:meth:`Skeleton.with_legs`); a clip without
        those joints is left out, saying why.

    The parameters are checked when the builder is made (:func:`build_params`), recorded in
    every library it builds and hashed into its key.

    References
    ----------
    L. Kovar, M. Gleicher, F. Pighin, "Motion Graphs", SIGGRAPH 2002, section 3 (the
    point-cloud distance, its local minima as transitions, the strongly connected
    component kept).
    """

    fps: float = 30.0
    mirror: bool = False
    categories: tuple | None = DEFAULT_CATEGORIES
    window: float = 1 / 3
    threshold: float | None = None
    threshold_factor: float = 2.5
    separation: float = 0.5
    min_loop: float = 1.0
    legs: tuple | None = None

    def __post_init__(self):
        if isinstance(self.categories, str):                  # one category named alone
            object.__setattr__(self, "categories", (self.categories,))
        elif self.categories is not None:
            try:
                cats = tuple(self.categories)
            except TypeError:
                raise LibraryError(f"LibraryBuilder: categories: expected category names (or None: all), "
                                   f"got {self.categories!r}") from None
            if not all(isinstance(c, str) for c in cats):
                raise LibraryError(f"LibraryBuilder: categories: expected category names, got {self.categories!r}")
            object.__setattr__(self, "categories", cats)
        self.params()                   # a value out of its range raises here, not mid-build

    def params(self) -> dict:
        """The parameters as a library records them (:func:`build_params`)."""
        return build_params(fps=self.fps, mirror=self.mirror, categories=self.categories, window=self.window,
                            threshold=self.threshold, threshold_factor=self.threshold_factor,
                            separation=self.separation, min_loop=self.min_loop, legs=self.legs)

    def build(self, sources=None, *, entries=None, scheduler: str | None = None, workers: int | None = None,
              search: str = "auto", progress=None) -> Library:
        """Build a library of ``sources`` (BVH files or folders; default: the shipped
        library's Bandai Namco clips) and find its transitions.

        ``entries``: the clips as :func:`collect_sources` lists them (made from ``sources``
        when None). ``scheduler``, ``workers``: run the transition search on Dask, on an
        existing cluster (its address) or a local one of ``workers`` processes; serial by
        default; the result is the same either way. ``search``: ``"exhaustive"`` (every
        window pair), ``"candidates"`` (nearest neighbours of canonical pose features,
        :class:`~motiongraph.candidates.CandidateSearch`), or ``"auto"``: candidates where
        the library is large and its windows' neighbourhoods small enough to pay (see
        :func:`choose_search`); recorded in the library's params. ``progress``: optional
        ``progress(stage, done, total, frames)``: stage ``"reading"`` (clips) or
        ``"searching"`` (clip pairs, or query chunks of the candidate search).
        """
        return _build(sources, fps=self.fps, mirror=self.mirror, categories=self.categories, window=self.window,
                      threshold=self.threshold, threshold_factor=self.threshold_factor, separation=self.separation,
                      min_loop=self.min_loop, legs=self.legs, entries=entries, scheduler=scheduler,
                      workers=workers, search=search, progress=progress)


def _build(sources, *, fps, mirror, categories, window, threshold, threshold_factor, separation, min_loop, legs,
           entries, scheduler, workers, search, progress) -> Library:
    """:meth:`LibraryBuilder.build` with the builder's parameters."""
    entries = collect_sources(sources, categories=categories) if entries is None else entries
    params = build_params(fps=fps, mirror=mirror, categories=categories, window=window, threshold=threshold,
                          threshold_factor=threshold_factor, separation=separation, min_loop=min_loop, legs=legs)
    fps = params["fps"]                         # checked and a float (a "30" from a config file)
    key = _indexed_key(entries, params)        # the caller's key came from the same index: not read again
    from .classify import category_from_name, classify, retarget, skeleton_difference
    clips, report, foreign = [], [], []
    skeleton, reference = None, None
    wanted = set(categories) if categories else None
    for n_read, e in enumerate(entries):
        if progress is not None:
            progress("reading", n_read, len(entries), 0)
        name = Path(e["path"]).stem
        row = {"file": str(e["path"]), "hint": category_from_name(name)}
        report.append(row)
        try:
            m = bvh.read(e["path"])
        except MotionGraphError as err:
            row.update(kept=False, why=f"unreadable: {str(err)[-120:]}")
            continue
        if m.stretch is not None:
            row.update(kept=False, why="its bones stretch (a constrained edit's output, not a capture)")
            continue
        if legs is not None:
            try:
                m = m.with_(skeleton=m.skeleton.with_legs(*params["legs"]))
            except MotionGraphError as err:
                row.update(kept=False, why=f"legs: {str(err)[:120]}")
                continue
        try:
            m.skeleton.legs
        except SkeletonError:
            row.update(kept=False, why="feet not found from the joint names (name the legs with "
                                       "--left-leg/--right-leg HIP,KNEE,ANKLE,TOE)")
            continue
        standing = bvh.standing_axis(m)
        if standing is not None:
            row.update(kept=False, why=f"the body stands along {'XYZ'[standing.axis]}, not Y ({standing.height:.2f} m "
                                       f"tall along it): a Z-up file? (a library reads Y-up files: "
                                       f"'motiongraph convert FILE OUT --up z' writes one)")
            continue
        if e.get("frames"):
            a, b = e["frames"][0], e["frames"][1]
            m = m[int(a or 0):(int(b) if b is not None else None)]
            if m.num_frames < 2:
                row.update(kept=False, why=f"its frame range {e['frames']} leaves under 2 frames")
                continue
        fp_native = _clip_footplants(m, e["path"])
        category = e["category"]
        if category == "auto":
            c = classify(m, fp_native)
            category = c.category
            row["measures"] = c.as_dict()
            row["why_class"] = c.reason + ("" if row["hint"] in ("unknown", category)
                                           else f" (its name says {row['hint']})")
        row["category"] = category
        if wanted is not None and category not in wanted:
            row.update(kept=False, why=f"classed {category}, not one of {', '.join(sorted(wanted))}")
            continue
        retargeted = ""
        if skeleton is None:
            skeleton, reference = m.skeleton, name
        else:
            diff = skeleton_difference(skeleton, m.skeleton)
            if diff and diff.startswith("bone lengths differ"):
                # another subject of the same topology: moved onto the reference skeleton
                m, ratio = retarget(m, skeleton)
                fp_native = _clip_footplants(m)
                retargeted = f"; retargeted onto {reference}'s skeleton (legs x{ratio:.3f})"
            elif diff:
                # another skeleton family: moved through joint maps once the reference
                # skeleton's own clips give its mean pose (after this loop)
                foreign.append((e, row, m, category, name, diff))
                continue
        m = m.resample(fps) if abs(m.fps - fps) > 1e-9 else m
        m = m.with_(skeleton=skeleton)
        fp = fp_native if fp_native.num_frames == m.num_frames and abs(fp_native.fps - fps) < 1e-9 \
            else _clip_footplants(m)
        row.update(kept=True, why=row.get("why_class", "category from the manifest") + retargeted)
        role = e.get("role", "graph")
        clips.append(Clip(name, m, fp, category, e["style"], str(e["source"]), False, role))
    if foreign and clips:
        from .jointmap import infer_map, pose_reference, retarget_mapped
        target_pose = pose_reference([c.motion for c in clips])
        try:
            tmap = infer_map(skeleton)
        except MotionGraphError as err:
            tmap, terr = None, str(err)
        for e, row, m, category, name, diff in foreign:
            if tmap is None:
                row.update(kept=False, why=f"skeleton differs from {reference}'s ({diff}), and {reference}'s "
                           f"cannot be mapped: {terr}")
                continue
            try:
                smap = infer_map(m.skeleton, e.get("joint_map"))
                m, ratio = retarget_mapped(m, skeleton, target_pose, source_map=smap, target_map=tmap)
            except MotionGraphError as err:
                row.update(kept=False, why=f"skeleton differs from {reference}'s ({diff}); {err}")
                continue
            m = m.resample(fps) if abs(m.fps - fps) > 1e-9 else m
            row.update(kept=True, why=row.get("why_class", "category from the manifest")
                       + f"; retargeted by joint map from {len(smap)} mapped joints onto {reference}'s skeleton "
                       f"(legs x{ratio:.3f})")
            clips.append(Clip(name, m, _clip_footplants(m), category, e["style"], str(e["source"]), False,
                              e.get("role", "graph")))
    elif foreign:
        for _, row, *_, diff in foreign:
            row.update(kept=False, why=f"skeleton differs from {reference}'s: {diff}")
    if mirror and clips:
        # one reference pose for the whole library, so every mirrored clip twists its
        # bones the same way and blends with the originals (Motion.mirror)
        from .motion import mirror_reference
        ref = mirror_reference([c.motion for c in clips])
        originals, clips = clips, []
        for c in originals:
            mm = c.motion.mirror(ref)
            clips += [c, Clip(c.name + "-mirror", mm, _clip_footplants(mm), _MIRROR_CATEGORY.get(c.category, c.category),
                              c.style, c.source, True, c.role)]
    if not clips:
        why = Counter(r["why"].split(":")[0].split(",")[0] for r in report)
        asked = f" (categories asked: {', '.join(categories)})" if categories else ""
        raise LibraryError("no clips to build a library from: " + "; ".join(f"{n} {w}" for w, n in why.most_common(4))
                           + asked)
    params = dict(params, clips_report=report)
    return from_clips(clips, params=params, key=key, scheduler=scheduler, workers=workers, search=search,
                      progress=progress)


SEARCHES = ("auto", "exhaustive", "candidates")
AUTO_MIN_WINDOWS = 10000     # below this the exhaustive search is at least as fast (benchmarks/candidate_search.py)
AUTO_MAX_SHARE = 0.6         # above this share of windows per query chunk, candidates may cost more than all pairs


def choose_search(features, threshold: float, search: str = "auto"):
    """``(name, fitted CandidateSearch or None, why)`` for a transition search.

    Measured on libraries made from the shipped walks (``benchmarks/candidate_search.py``,
    2 cores): the candidates took 11.0 s against 34.3 s for all pairs on 33,510 windows
    (each chunk of queries meeting 41% of the windows), 4.4 s against 7.7 s on 16,106
    (36%), 1.9 s against 1.9 s on 7,900, 1.2 s against 0.5 s on 3,950: below
    ``AUTO_MIN_WINDOWS`` windows the exhaustive search is as fast or faster. A library of
    one kind of motion, where every gait cycle matches every other, meets a large share.
    """
    if search not in SEARCHES:
        raise LibraryError(f"search must be one of {', '.join(SEARCHES)}, got {search!r}")
    n = sum(len(f.y) for f in features if f is not None)
    if search == "exhaustive" or (search == "auto" and n < AUTO_MIN_WINDOWS):
        return "exhaustive", None, f"{n} windows" + (" (under the candidate-search size)" if search == "auto" else "")
    from .candidates import CandidateSearch
    cs = CandidateSearch().fit(features, threshold)
    if search == "candidates":
        return "candidates", cs, f"{n} windows, as asked"
    share = cs.neighbour_share()
    if share >= AUTO_MAX_SHARE:
        return "exhaustive", None, f"{n} windows, each near {100 * share:.0f}% of the library"
    return "candidates", cs, f"{n} windows, each near {100 * share:.0f}% of the library"


MAX_MIRROR_DISCREPANCY_DEG = 15.0


def _mirror_discrepancy(clips) -> float:
    """Degrees: the largest difference, over the joints below the root, between the mean
    local rotation of the unmirrored clips and that of the mirrored ones. Where mirroring
    keeps each bone's twist (a reference pose, :meth:`Motion.mirror`) the two means are a
    few degrees apart and blends between them are safe; where it flips a twist they are
    up to 180 degrees apart, and a blend would swing the limb round."""
    from . import quat
    sk = clips[0].motion.skeleton
    a = quat.mean(np.concatenate([c.motion.rotations for c in clips if not c.mirrored]))
    b = quat.mean(np.concatenate([c.motion.rotations for c in clips if c.mirrored]))
    d = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1)))
    return float(d[sk.root + 1:].max()) if sk.num_joints > sk.root + 1 else 0.0


def from_clips(clips, *, params: dict | None = None, key: str = "", scheduler: str | None = None,
               workers: int | None = None, client=None, search: str = "auto", progress=None) -> Library:
    """Find the transitions among ready :class:`Clip` s (one skeleton and fps) and make a
    :class:`Library`. ``params`` as :meth:`LibraryBuilder.build` records them (defaults filled in)."""
    clips = tuple(clips)
    if not clips:
        raise LibraryError("a library needs at least one clip")
    skeleton = clips[0].motion.skeleton
    fps = clips[0].motion.fps
    for c in clips:
        if not c.motion.skeleton.is_compatible(skeleton, atol=0.01) or abs(c.motion.fps - fps) > 1e-9:
            raise LibraryError(f"clip {c.name}: another skeleton or frame rate than {clips[0].name}")
    p = build_params(fps=fps, mirror=any(c.mirrored for c in clips), categories=None)
    p.update(params or {})
    k = max(2, int(round(p["window_s"] * fps)))
    root_and_below = np.arange(skeleton.root, skeleton.num_joints)
    in_graph = [n for n, c in enumerate(clips) if c.role != "family"]
    if not in_graph:
        raise LibraryError("a library needs at least one clip in the motion graph (role 'graph')")
    # family-only clips are not searched for transitions (their features are never needed)
    feats = [window_features(c.motion.positions, k, root_and_below) if c.role != "family" else None
             for c in clips]
    min_gap = int(round(p["min_loop_s"] * fps))
    thr = p["threshold"] if p["threshold"] is not None else relative_threshold(
        [feats[n] for n in in_graph], factor=p["threshold_factor"], min_gap=min_gap)
    p["threshold_used"] = float(thr)
    p["window"] = k
    sep = max(1, int(round(p["separation_s"] * fps)))
    # Mirrored clips are exact as poses, but on a skeleton whose rest frames are not
    # left/right symmetric (Maya-style joint orients, as in the Bandai files) their local
    # rotations follow another convention, and blends between mirrored and unmirrored clips
    # swing the limbs. There, mirrored clips connect only among themselves.
    mixing = True
    if any(c.mirrored for c in clips) and any(not c.mirrored for c in clips):
        p["mirror_discrepancy_deg"] = round(_mirror_discrepancy(clips), 2)
        mixing = p["mirror_discrepancy_deg"] < MAX_MIRROR_DISCREPANCY_DEG
    p["mirror_mixing"] = mixing
    pairs = [(a, b) for a in in_graph for b in in_graph if mixing or clips[a].mirrored == clips[b].mirrored]
    if scheduler or workers or client is not None:
        from .distributed import search
        sub = [feats[n] for n in in_graph]
        trans = search(sub, threshold=thr, separation=sep, min_gap=min_gap, scheduler=scheduler,
                       workers=workers, client=client)
        trans = [t._replace(a=in_graph[t.a], b=in_graph[t.b]) for t in trans]
        trans = [t for t in trans if mixing or clips[t.a].mirrored == clips[t.b].mirrored]
        p["search"] = {"method": "exhaustive", "why": "on Dask"}
    else:
        method, cs, why = choose_search(feats, thr, search)
        frames = sum(clips[n].num_frames for n in in_graph)
        show = (lambda d, t: progress("searching", d, t, frames)) if progress is not None else None
        if cs is None:
            trans = find_transitions(feats, threshold=thr, separation=sep, min_gap=min_gap, pairs=pairs,
                                     progress=show)
        else:
            allowed = set(pairs)
            trans = cs.transitions(separation=sep, min_gap=min_gap, allowed=lambda a, b: (a, b) in allowed,
                                   progress=show)
        p["search"] = {"method": method, "why": why}
    return Library(skeleton=skeleton, fps=float(fps), clips=clips, transitions=tuple(trans), params=p, key=key)


# -- save / load ---------------------------------------------------------------------
def _skeleton_json(sk: Skeleton) -> dict:
    return {"names": list(sk.names), "parents": sk.parents.tolist(), "offsets": sk.offsets.tolist(),
            "channels": [list(c) for c in sk.channels], "end_sites": sk.end_sites.tolist(),
            "end_parents": sk.end_parents.tolist(), "root": sk.root,
            "legs": [list(l) for l in sk.legs_override] if sk.legs_override else None}


def _skeleton_from(d: dict) -> Skeleton:
    return Skeleton(names=tuple(d["names"]), parents=np.array(d["parents"]), offsets=np.array(d["offsets"]),
                    channels=tuple(tuple(c) for c in d["channels"]), end_sites=np.array(d["end_sites"]),
                    end_parents=np.array(d["end_parents"]), root=int(d["root"]),
                    legs_override=tuple(tuple(l) for l in d["legs"]) if d.get("legs") else None)


def save(library: Library, folder) -> Path:
    """Write ``arrays.npz`` and ``library.json`` into ``folder`` (created), atomically each."""
    folder = make_folder(folder)
    import io
    lengths = [c.num_frames for c in library.clips]
    arrays = {
        "rotations": np.concatenate([c.motion.rotations for c in library.clips]),
        "root_translation": np.concatenate([c.motion.root_translation for c in library.clips]),
        "contacts": np.concatenate([c.footplants.contacts for c in library.clips]),
        "lengths": np.array(lengths, dtype=np.int64),
        "transitions": np.array([list(t) for t in library.transitions], dtype=np.float64).reshape(-1, 8),
    }
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    meta = {
        "format": "motiongraph-library", "version": FORMAT_VERSION, "key": library.key,
        "arrays_sha256": hashlib.sha256(data).hexdigest(), "fps": library.fps, "params": library.params,
        "skeleton": _skeleton_json(library.skeleton),
        "units": list(library.clips[0].motion.units) if library.clips else ["m", 1.0],
        "footplant_joints": library.clips[0].footplants.joints.tolist() if library.clips else [],
        "clips": [{"name": c.name, "category": c.category, "style": c.style, "source": c.source,
                   "mirrored": c.mirrored, "role": c.role, "frames": c.num_frames} for c in library.clips],
        "built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    meta["meta_sha256"] = _meta_hash(meta)
    atomic_write_bytes(folder / "arrays.npz", data)
    atomic_write_text(folder / "library.json", json.dumps(meta, indent=1) + "\n")
    return folder


def _meta_hash(meta: dict) -> str:
    """Checksum of a library's metadata (everything but the checksum itself)."""
    body = {k: v for k, v in meta.items() if k != "meta_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _check_params(params) -> None:
    """The build parameters a saved library must carry, with sensible types and values."""
    if not isinstance(params, dict):
        raise LibraryError("its parameters are missing")
    for key, kind, ok in (("window", int, lambda v: 2 <= v <= 10000), ("fps", (int, float), lambda v: 0 < v <= 1e5),
                          ("threshold_used", (int, float), lambda v: v > 0)):
        v = params.get(key)
        if isinstance(v, bool) or not isinstance(v, kind) or not ok(v):
            raise LibraryError(f"its parameter {key!r} is missing or invalid ({str(v)[:30]!r})")


def read_meta(folder) -> dict:
    folder = Path(folder)
    f = folder / "library.json"
    if not f.is_file():
        raise LibraryError(f"{folder}: not a motiongraph library (no library.json); build one with "
                           "'motiongraph library build --out DIR'")
    try:
        meta = json.loads(read_regular(f, MAX_TEXT_BYTES, "library.json", LibraryError))
    except LibraryError:
        raise
    except (ValueError, OSError, RecursionError) as e:
        raise LibraryError(f"{f}: corrupted library metadata ({str(e)[:80]})") from None
    if not isinstance(meta, dict) or meta.get("format") != "motiongraph-library":
        raise LibraryError(f"{f}: not a motiongraph library")
    if meta.get("version") != FORMAT_VERSION:
        raise LibraryError(f"{f}: library format {str(meta.get('version'))[:20]}, this motiongraph reads "
                           f"{FORMAT_VERSION}; rebuild it")
    if meta.get("meta_sha256") != _meta_hash(meta):
        raise LibraryError(f"{f}: metadata changed or corrupted (checksum mismatch); rebuild the library")
    try:
        _check_params(meta.get("params"))
    except LibraryError as e:
        raise LibraryError(f"{f}: {e}; rebuild the library") from None
    return meta


def _npz_arrays(data: bytes, names) -> dict:
    """The arrays ``names`` of the ``.npz`` file whose bytes are ``data``, each a read-only
    view of ``data`` where its member is stored uncompressed (as :func:`numpy.savez` writes
    them): ``np.load`` copies every array through the zip reader in small chunks, a third
    of a cached library's load. The caller has checked ``data``'s checksum; an object
    array, a member that runs past the file or a malformed header raises ``ValueError``
    (or ``KeyError``, ``zipfile.BadZipFile``)."""
    import io
    from numpy.lib import format as npy
    out = {}
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        for n in names:
            info = z.getinfo(n + ".npy")
            if info.compress_type != zipfile.ZIP_STORED:
                with z.open(info) as f:
                    out[n] = npy.read_array(f, allow_pickle=False)
                continue
            h = info.header_offset
            if data[h:h + 4] != b"PK\x03\x04":
                raise ValueError(f"{n}: no zip entry where the directory says")
            start = h + 30 + int.from_bytes(data[h + 26:h + 28], "little") + int.from_bytes(data[h + 28:h + 30], "little")
            end = start + info.file_size
            if end > len(data):
                raise ValueError(f"{n}: runs past the end of the file")
            head = io.BytesIO(data[start:min(end, start + (1 << 20))])
            version = npy.read_magic(head)
            if version == (1, 0):
                shape, fortran, dtype = npy.read_array_header_1_0(head)
            elif version == (2, 0):
                shape, fortran, dtype = npy.read_array_header_2_0(head)
            else:
                raise ValueError(f"{n}: .npy format {version}")
            if dtype.hasobject:
                raise ValueError(f"{n}: an object array")
            count = int(np.prod(shape, dtype=np.int64))
            offset = start + head.tell()
            if offset + count * dtype.itemsize != end:
                raise ValueError(f"{n}: {shape} {dtype} does not fill its entry")
            a = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            out[n] = a.reshape(shape[::-1]).T if fortran else a.reshape(shape)
    return out


def load(folder) -> Library:
    """Load a saved library; ``LibraryError`` if it is missing, truncated or corrupted."""
    folder = Path(folder)
    meta = read_meta(folder)
    npz = folder / "arrays.npz"
    try:
        data = read_regular(npz, MAX_ARRAYS_BYTES, "library's arrays.npz", LibraryError)
    except OSError as e:
        raise LibraryError(f"{npz}: cannot read ({e.strerror or e})") from None
    if hashlib.sha256(data).hexdigest() != meta.get("arrays_sha256"):
        raise LibraryError(f"{npz}: corrupted or truncated (checksum mismatch); rebuild the library")
    try:
        arrays = _npz_arrays(data, ("rotations", "root_translation", "contacts", "lengths", "transitions"))
        sk = _skeleton_from(meta["skeleton"])
        fps = float(meta["fps"])
        units = Units(str(meta["units"][0]), float(meta["units"][1]))
        fj = np.array(meta["footplant_joints"], dtype=int)
        offsets = np.r_[0, np.cumsum(arrays["lengths"])]
        if offsets[-1] != len(arrays["rotations"]) or len(meta["clips"]) != len(arrays["lengths"]):
            raise ValueError("clip lengths do not match the arrays")
        legs_cols = ("left", "left", "right", "right")
        roles = ("ankle", "toe", "ankle", "toe")
        clips = []
        for n, c in enumerate(meta["clips"]):
            sl = slice(offsets[n], offsets[n + 1])
            m = Motion(skeleton=sk, rotations=arrays["rotations"][sl], root_translation=arrays["root_translation"][sl],
                       fps=fps, units=units, name=c["name"])
            fp = Footplants(fj, legs_cols, roles, arrays["contacts"][sl], fps)
            role = c.get("role", "graph")
            if role not in ("graph", "family"):
                raise ValueError(f"clip {c['name']!r} has role {role!r}, expected 'graph' or 'family'")
            clips.append(Clip(c["name"], m, fp, c["category"], c.get("style", ""), c.get("source", ""),
                              bool(c.get("mirrored", False)), role))
        trans = tuple(Transition(int(t[0]), int(t[1]), int(t[2]), int(t[3]), float(t[4]), float(t[5]), float(t[6]),
                                 float(t[7])) for t in arrays["transitions"])
        for t in trans:
            if not (0 <= t.a < len(clips) and 0 <= t.b < len(clips)):
                raise ValueError("a transition names a clip that is not there")
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError, IndexError, MotionGraphError) as e:
        raise LibraryError(f"{folder}: corrupted library ({e}); rebuild it") from None
    return Library(skeleton=sk, fps=fps, clips=tuple(clips), transitions=trans, params=meta["params"],
                   key=meta.get("key", ""))


def _load_current(folder: Path, key: str, why: list | None = None):
    """The library saved in ``folder`` if it was built from inputs and parameters with this
    ``key`` and is intact, else None (missing, stale or corrupted: to be rebuilt); a
    corrupted copy's error is appended to ``why``."""
    if not (folder / "library.json").is_file():
        return None
    try:
        return load(folder) if read_meta(folder).get("key") == key else None
    except LibraryError as e:
        if why is not None:
            why.append(str(e))
        return None


def _expect_builder(builder) -> LibraryBuilder:
    if builder is None:
        return LibraryBuilder()
    if not isinstance(builder, LibraryBuilder):
        raise LibraryError(f"builder: expected a motiongraph.library.LibraryBuilder, got {type(builder).__name__}")
    return builder


def load_or_build(folder, sources=None, *, builder: LibraryBuilder | None = None, force: bool = False,
                  scheduler=None, workers=None, search="auto", progress=None):
    """``(library, rebuilt)``: the saved library in ``folder`` if its key matches the inputs
    and ``builder``'s parameters (default :class:`LibraryBuilder`'s), else a fresh build
    saved there (also when the saved one is corrupted)."""
    folder = Path(folder)
    builder = _expect_builder(builder)
    entries = collect_sources(sources, categories=builder.categories)
    current = None if force else _load_current(folder, _indexed_key(entries, builder.params()))
    if current is not None:
        return current, False
    lib = builder.build(sources, entries=entries, scheduler=scheduler, workers=workers, search=search,
                        progress=progress)
    save(lib, folder)
    return lib, True


# -- the persistent cache ---------------------------------------------------------------
def cached(sources=None, *, builder: LibraryBuilder | None = None) -> tuple:
    """``(library, how)``: the library of ``sources`` built by ``builder`` (default
    :class:`LibraryBuilder`'s parameters), from the persistent cache (:func:`cache_dir`) when a saved copy with the
    same key (a hash of every input file and parameter) is there and intact, else built and
    saved there (atomically; a corrupted copy is rebuilt), its default gait family with it.
    ``how`` is ``"cached"``, ``"built"``, ``"rebuilt (...)"`` where the cached copy could not
    be read, or ``"built, not cached (...)"`` when the cache folder cannot be written."""
    builder = _expect_builder(builder)
    entries = collect_sources(sources, categories=builder.categories)
    key = _indexed_key(entries, builder.params())
    folder = cache_dir() / "libraries" / key[:24]
    corrupt = []
    lib = _load_current(folder, key, corrupt)
    if lib is not None:
        if not load_family(lib, folder):      # missing or corrupted: made and saved again
            try:
                save_family(lib, folder)
            except (OSError, MotionGraphError):
                pass
        return lib, "cached"
    lib = builder.build(sources, entries=entries)
    try:
        save(lib, folder)
        save_family(lib, folder)
    except OSError as e:
        return lib, f"built, not cached ({e.strerror or e})"
    except MotionGraphError as e:      # the cache folder cannot be made
        return lib, f"built, not cached ({e})"
    if corrupt:
        return lib, f"rebuilt (the cached copy could not be read: {corrupt[0].split('; rebuild')[0][-160:]})"
    return lib, "built"


_FAMILY_FIELDS = ("rotations", "height", "step", "turn", "contacts", "time", "clip", "start", "stop", "successor")


def save_family(library: Library, folder) -> None:
    """Write the library's default gait family (``family.npz`` and ``family.json``, with a
    checksum and the library's key) beside a saved library, atomically; nothing if it has
    none."""
    import io
    fam = library.family()
    if fam is None:
        return
    buf = io.BytesIO()
    np.savez(buf, **{k: getattr(fam, k) for k in _FAMILY_FIELDS})
    data = buf.getvalue()
    meta = {"format": "motiongraph-gait-family", "version": 1, "library_key": library.key,
            "sha256": hashlib.sha256(data).hexdigest(), "style": fam.style, "fps": fam.fps,
            "steps_per_cycle": fam.steps_per_cycle, "margin_steps": fam.margin_steps,
            "split_step": fam.split_step, "ramp": fam.ramp}
    folder = Path(folder)
    atomic_write_bytes(folder / "family.npz", data)
    atomic_write_text(folder / "family.json", json.dumps(meta) + "\n")


def load_family(library: Library, folder) -> bool:
    """Give ``library`` the default gait family saved beside it in ``folder``; False (and
    nothing changed) when it is missing, corrupted, or another library's."""
    from .gait import WALKING_CATEGORIES, GaitFamily
    folder = Path(folder)
    try:
        meta = json.loads(read_regular(folder / "family.json", MAX_TEXT_BYTES, "family.json"))
        data = read_regular(folder / "family.npz", MAX_ARRAYS_BYTES, "family.npz")
        if (meta.get("format") != "motiongraph-gait-family" or meta.get("library_key") != library.key
                or meta.get("sha256") != hashlib.sha256(data).hexdigest()):
            return False
        arrays = _npz_arrays(data, _FAMILY_FIELDS)
        fam = GaitFamily(skeleton=library.skeleton, fps=float(meta["fps"]), units=library.clips[0].motion.units,
                         style=str(meta["style"]), steps_per_cycle=int(meta["steps_per_cycle"]),
                         margin_steps=int(meta["margin_steps"]), split_step=int(meta["split_step"]),
                         ramp=float(meta["ramp"]), **arrays)
    except (OSError, ValueError, KeyError, TypeError, RecursionError, AttributeError, OverflowError, zipfile.BadZipFile,
            MotionGraphError):
        return False
    memo(library)[("family", None, WALKING_CATEGORIES)] = fam
    return True
