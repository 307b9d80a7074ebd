"""Motion graph: alignment, distance, candidates, pruning, blending and saved libraries."""
from __future__ import annotations


import networkx as nx
import numpy as np
import pytest

import motiongraph as mg
from motiongraph import metrics, quat
from motiongraph.blend import Piece, alpha, assemble
from motiongraph.errors import LibraryError
from motiongraph.graph import (align_point_clouds, alignment, clip_distances, distance_block, minima_below,
                               window_features)
from motiongraph.library import LibraryBuilder, load, load_or_build, save
from motiongraph.resources import shipped_clip

from conftest import load as load_clip

SMALL = ["dataset-2_walk_normal_001", "dataset-2_walk_normal_003", "dataset-2_walk-turn-left_normal_001",
         "dataset-2_walk-turn-right_normal_001"]


@pytest.fixture(scope="module")
def small_library():
    return LibraryBuilder().build([shipped_clip(n) for n in SMALL])


def test_alignment_recovers_known_transform():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 3))
    theta, x0, z0 = 2.5, 1.3, -0.7  # beyond +-pi/2: atan would land in the wrong quadrant
    p = quat.yaw_rotate(theta, q) + np.array([x0, 0.0, z0])
    th, tx, tz = align_point_clouds(p, q)
    assert th == pytest.approx(theta, abs=1e-12)
    assert (tx, tz) == pytest.approx((x0, z0), abs=1e-12)
    # the batched closed form agrees on windows of a real clip moved by a known transform
    m = load_clip("dataset-2_walk_normal_003")
    P = m.positions[:, m.skeleton.root:]
    moved = quat.yaw_rotate(theta, P) + np.array([x0, 0.0, z0])
    fa, fb = window_features(moved, 10), window_features(P, 10)
    th2, tx2, tz2 = alignment(fa, 40, fb, 40)
    assert th2 == pytest.approx(theta - 2 * np.pi if theta > np.pi else theta, abs=1e-5)
    assert (tx2, tz2) == pytest.approx((x0, z0), abs=1e-4)
    assert distance_block(fa, fb)[40, 40] < 1e-3


def test_distance_zero_to_itself_and_symmetric():
    m = load_clip("dataset-2_walk_normal_003")
    f = window_features(m.positions[:, m.skeleton.root:], 10)
    D = distance_block(f, f)
    assert np.abs(np.diag(D)).max() < 1e-5
    assert np.allclose(D, D.T, atol=1e-6)
    other = load_clip("dataset-2_walk_normal_001")
    g = window_features(other.positions[:, other.skeleton.root:], 10)
    assert np.allclose(distance_block(f, g), distance_block(g, f).T, atol=1e-6)


def test_exact_costs_are_the_whole_windows_sums_bit_for_bit():
    """The exact costs read each window's ground squared norm from its features: the same
    bits as summing the gathered window itself, one pair at a time or many at once."""
    from motiongraph.graph import costs_among, exact_distances
    a, b = load_clip("dataset-2_walk_normal_003"), load_clip("dataset-2_walk-turn-left_normal_001")
    fa, fb = (window_features(m.positions[:, m.skeleton.root:], 10) for m in (a, b))
    rng = np.random.default_rng(4)
    i, w = rng.integers(0, len(fa.sq), 300), rng.integers(0, len(fb.sq), 300)
    xa, xb = fa.xz[i].astype(np.float64), fb.xz[w].astype(np.float64)
    sq = np.sum((xa * xa).reshape(300, -1), axis=-1) + np.sum((xb * xb).reshape(300, -1), axis=-1)
    num = np.sum(xa[..., 0] * xb[..., 1] - xa[..., 1] * xb[..., 0], axis=-1)
    den = np.sum(xa[..., 0] * xb[..., 0] + xa[..., 1] * xb[..., 1], axis=-1)
    D = sq + np.sum((fa.y[i] - fb.y[w]) ** 2, axis=-1) - 2.0 * np.sqrt(num * num + den * den)
    want = np.sqrt(np.maximum(D, 0.0) / fa.y.shape[1])
    assert np.array_equal(exact_distances(fa, i, fb, w), want)
    one = np.array([exact_distances(fa, i[n:n + 1], fb, w[n:n + 1])[0] for n in range(0, 300, 37)])
    assert np.array_equal(one, want[::37])
    cost, _ = costs_among([fa, fb], np.zeros(300, int), i, np.ones(300, int), w)
    assert np.array_equal(cost, want)


def test_clip_distances_match_whole_window_products_on_real_clips():
    """The diagonal sums of few-frame products are the windows' distances: on two real clips
    (one moved far from the origin and turned, so a careless sum would cancel), at the
    shipped window and at 120 fps's, where the slices are four frames wide."""
    a, b = load_clip("dataset-2_walk_normal_003"), load_clip("dataset-2_walk-turn-left_normal_001")
    far = quat.yaw_rotate(1.1, a.positions[:, a.skeleton.root:]) + np.array([250.0, 0.0, -80.0])
    for k in (10, 40, 7):
        fa, fb = window_features(far, k), window_features(b.positions[:, b.skeleton.root:], k)
        for x, y in ((fa, fb), (fb, fa), (fa, fa)):
            D = clip_distances(x, y)
            assert D.shape == (len(x.sq), len(y.sq))
            assert np.abs(D - distance_block(x, y)).max() < 1e-5
    with pytest.raises(LibraryError, match="10 and 40"):
        clip_distances(window_features(far, 10), window_features(far, 40))
    from motiongraph.graph import clip_slices
    f10 = window_features(far, 10)
    assert np.abs(clip_distances(f10, f10, clip_slices(f10, 5), clip_slices(f10, 5))
                  - clip_distances(f10, f10)).max() < 1e-6
    with pytest.raises(LibraryError, match="divisor"):
        clip_distances(f10, f10, clip_slices(f10, 3), clip_slices(f10, 3))


def test_sparse_minima_are_the_minimum_filters_minima():
    """minima_below picks exactly what a dense minimum filter picks, ties, NaN, infinities and
    rejected entries included."""
    from scipy.ndimage import minimum_filter
    rng = np.random.default_rng(7)
    for trial in range(40):
        n, m = rng.integers(1, 60, size=2)
        D = np.round(rng.random((n, m)), 1 if trial % 2 else 6)      # coarse values make ties
        D[rng.random((n, m)) < 0.05] = np.nan
        D[rng.random((n, m)) < 0.05] = np.inf
        size = int(rng.choice([1, 3, 5, 17]))
        thr = float(rng.random())
        keep = (lambda i, w: (i >= 1) & (np.abs(i - w) >= 2)) if trial % 3 == 0 else None
        ref = np.where(np.isfinite(D), D, np.inf)
        if keep is not None:
            ii, ww = np.indices((n, m))
            ref[~keep(ii, ww)] = np.inf
        want = np.isfinite(ref) & (ref <= minimum_filter(ref, size=size, mode="constant", cval=np.inf)) & (ref < thr)
        i, w = minima_below(D, thr, size, keep)
        got = np.zeros((n, m), bool)
        got[i, w] = True
        assert np.array_equal(got, want), trial


def test_transitions_are_local_minima_below_threshold(small_library):
    lib = small_library
    thr = lib.params["threshold_used"]
    k = lib.window
    feats = [window_features(c.motion.positions, k, np.arange(lib.skeleton.root, lib.skeleton.num_joints))
             for c in lib.clips]
    sep = int(round(lib.params["separation_s"] * lib.fps))
    assert len(lib.transitions) > 0
    for t in lib.transitions:
        assert t.cost < thr
        D = distance_block(feats[t.a], feats[t.b])
        D[0, :] = np.inf   # transitions leave after the first frame ...
        D[:, -1] = np.inf  # ... and land before the last
        w = t.j - k + 1
        assert D[t.i, w] == pytest.approx(t.cost, abs=1e-6)
        win = D[max(0, t.i - sep):t.i + sep + 1, max(0, w - sep):w + sep + 1]
        if t.a == t.b:
            continue  # the masked diagonal makes the neighbourhood differ
        assert D[t.i, w] <= win.min() + 1e-9
    # cyclic repeats exist: a clip jumping back to an earlier frame of itself
    assert any(t.a == t.b and t.j < t.i for t in lib.transitions)


def test_pruned_graph_is_strongly_connected(small_library):
    G = small_library.graph()
    assert G.number_of_nodes() > 10
    assert nx.is_strongly_connected(G)
    # every node can reach every other (checked from a few nodes)
    nodes = list(G.nodes)
    for n in nodes[:: max(1, len(nodes) // 5)]:
        assert len(nx.descendants(G, n)) == len(nodes) - 1


def test_blended_transition_is_smooth_and_clean(small_library):
    lib = small_library
    k = lib.window
    rng = np.random.default_rng(0)
    ts = [t for t in lib.transitions if t.a != t.b]
    picks = [ts[i] for i in rng.choice(len(ts), size=min(8, len(ts)), replace=False)]
    own = max(metrics.pops(c.motion).max for c in lib.clips)
    from motiongraph.constraints import Footplants
    from motiongraph.solve import cleanup
    for t in picks:
        a, b = lib.clips[t.a], lib.clips[t.b]
        s0 = max(0, t.i - 45)
        e1 = min(b.num_frames, t.j + 1 + 45)
        asm = assemble(lib.clips, [Piece(t.a, s0, t.i), Piece(t.b, t.j + 1, e1, t)], k=k)
        fp0 = a.footplants
        fp = Footplants(fp0.joints, fp0.legs, fp0.roles, asm.contacts, lib.fps)
        clean = cleanup(asm.motion, fp).motion
        assert metrics.pops(clean).max <= 1.5 * own
        # plants that span the seam stay put (the others are the clips' own, tested elsewhere)
        d = metrics.footplant_drift(clean)
        seam = (t.i - s0, t.i - s0 + k)
        at_seam = np.array([v for v, (_, a0, a1) in zip(d.values, d.plants) if a0 < seam[1] and a1 > seam[0]])
        if len(at_seam):
            assert at_seam.mean() <= 1.0 and at_seam.max() <= 2.0, at_seam
        # the seam is continuous: the root does not jump between frames
        r = clean.positions[:, lib.skeleton.root]
        assert np.linalg.norm(np.diff(r, axis=0), axis=1).max() < 0.1


def test_blend_weights():
    w = alpha(10)
    assert w[-1] == pytest.approx(0.0) and 0.99 > w[0] > 0.95
    assert np.all(np.diff(w) < 0)


def test_saved_library_round_trip_and_corruption(small_library, tmp_path):
    d = save(small_library, tmp_path / "lib")
    again = load(d)
    assert len(again.clips) == len(small_library.clips)
    assert again.transitions == small_library.transitions
    for a, b in zip(again.clips, small_library.clips):
        assert np.array_equal(a.motion.rotations, b.motion.rotations)
        assert np.array_equal(a.footplants.contacts, b.footplants.contacts)
        assert a.category == b.category
    assert again.info()["nodes_kept"] == small_library.info()["nodes_kept"]
    # truncated arrays: refused, never half-loaded
    arr = d / "arrays.npz"
    data = arr.read_bytes()
    arr.write_bytes(data[: len(data) // 2])
    with pytest.raises(LibraryError, match="corrupted|truncated"):
        load(d)
    arr.write_bytes(data)
    (d / "library.json").write_text("{not json")
    with pytest.raises(LibraryError, match="corrupted"):
        load(d)
    with pytest.raises(LibraryError, match="not a motiongraph library"):
        load(tmp_path / "nowhere")


def test_rebuild_is_keyed_by_inputs(tmp_path):
    src = tmp_path / "clips"
    src.mkdir()
    for n in SMALL[:2]:
        (src / f"{n}.bvh").write_bytes(shipped_clip(n).read_bytes())
    lib, rebuilt = load_or_build(tmp_path / "lib", [src])
    assert rebuilt
    _, rebuilt = load_or_build(tmp_path / "lib", [src])
    assert not rebuilt  # nothing changed: loaded, not rebuilt
    # a changed clip is noticed
    m = mg.read_bvh(src / f"{SMALL[0]}.bvh")
    mg.write_bvh(m[:200], src / f"{SMALL[0]}.bvh")
    lib2, rebuilt = load_or_build(tmp_path / "lib", [src])
    assert rebuilt and lib2.clips[0].num_frames == 200
    # a corrupted saved library is rebuilt
    (tmp_path / "lib" / "arrays.npz").write_bytes(b"garbage")
    _, rebuilt = load_or_build(tmp_path / "lib", [src])
    assert rebuilt


def test_other_skeleton_is_retargeted_by_joint_map_or_dropped_and_said(tmp_path):
    lib = LibraryBuilder(categories=None).build([shipped_clip("dataset-2_walk_normal_001"), shipped_clip("12_01")])
    assert [c.name for c in lib.clips] == ["dataset-2_walk_normal_001", "12_01"]
    (row,) = [r for r in lib.info()["clips_report"] if r["file"].endswith("12_01.bvh")]
    assert row["kept"] and "retargeted by joint map" in row["why"]
    # a skeleton with no arms cannot be mapped: dropped, with what is missing named
    import motiongraph as mg
    from motiongraph.skeleton import Skeleton
    m = mg.read_bvh(shipped_clip("dataset-2_walk_normal_003"))
    sk = m.skeleton
    keep = [j for j, n in enumerate(sk.names) if not any(k in n for k in ("Arm", "Hand", "Shoulder"))]
    new = {o: k for k, o in enumerate(keep)}
    armless = Skeleton(names=tuple(sk.names[j] for j in keep),
                       parents=np.array([new[sk.parents[j]] if sk.parents[j] >= 0 else -1 for j in keep]),
                       offsets=sk.offsets[keep], channels=tuple(sk.channels[j] for j in keep), root=new[sk.root])
    f = tmp_path / "armless.bvh"
    mg.write_bvh(m.with_(skeleton=armless, rotations=m.rotations[:, keep]), f)
    lib = LibraryBuilder(categories=None).build([shipped_clip("dataset-2_walk_normal_001"), f])
    (row,) = [r for r in lib.info()["clips_report"] if r["file"].endswith("armless.bvh")]
    assert not row["kept"] and "skeleton differs" in row["why"] and "left hand" in row["why"], row["why"]
    with pytest.raises(LibraryError, match="no clips to build a library from: 1 classed"):
        LibraryBuilder().build([shipped_clip("01_01")])          # a jump: classed other, not a walk or turn
    with pytest.raises(LibraryError, match=r"1 classed walk \(categories asked: runn\)"):
        LibraryBuilder(categories=["runn"]).build([shipped_clip("dataset-2_walk_normal_001")])     # a misspelt category


def test_a_library_is_built_from_one_path_or_many_and_says_what_it_expected():
    """`build("clips/")` iterated the string letter by letter, `build(123)` raised a
    TypeError, and an fps given as text passed the check and failed further in."""
    one = str(shipped_clip("dataset-2_walk_normal_001"))
    lib = LibraryBuilder(fps="30").build(one)
    assert [c.name for c in lib.clips] == ["dataset-2_walk_normal_001"] and lib.fps == 30.0
    assert [c.name for c in LibraryBuilder().build((one,)).clips] == ["dataset-2_walk_normal_001"]
    with pytest.raises(LibraryError, match="sources: expected BVH files or folders .* got int"):
        LibraryBuilder().build(123)


def test_a_clip_that_does_not_stand_along_y_is_left_out_of_a_library_and_said(tmp_path):
    import dataclasses
    import motiongraph as mg
    from motiongraph import bvh, quat
    m = mg.read_bvh(shipped_clip("12_01"))
    q = quat.inv(bvh._Z_TO_Y)                      # as a Z-up file holds it
    rot = m.rotations.copy()
    rot[:, 0] = quat.mul(q, rot[:, 0])
    f = tmp_path / "zup.bvh"
    mg.write_bvh(dataclasses.replace(m, rotations=rot, root_translation=quat.mul_vec(q, m.root_translation)), f)
    lib = LibraryBuilder(categories=None).build([shipped_clip("dataset-2_walk_normal_001"), f])
    assert [c.name for c in lib.clips] == ["dataset-2_walk_normal_001"]
    (row,) = [r for r in lib.info()["clips_report"] if r["file"].endswith("zup.bvh")]
    assert not row["kept"] and "stands along Z" in row["why"] and "--up z" in row["why"], row["why"]


def test_a_library_of_clips_whose_names_do_not_give_the_legs_is_built_with_them_named(tmp_path):
    import dataclasses
    import motiongraph as mg
    m = mg.read_bvh(shipped_clip("12_01"))
    odd = dataclasses.replace(m.skeleton, names=tuple(n.replace("Toe", "Tip") for n in m.skeleton.names))
    f = tmp_path / "odd.bvh"
    mg.write_bvh(m.with_(skeleton=odd), f)
    with pytest.raises(LibraryError, match="feet not found from the joint names .*--left-leg"):
        LibraryBuilder(categories=None).build([f])
    # one such clip in a folder is left out, saying why, not the whole build refused
    lib = LibraryBuilder(categories=None).build([f, shipped_clip("dataset-2_walk_normal_001")])
    assert [c.name for c in lib.clips] == ["dataset-2_walk_normal_001"]
    (row,) = [r for r in lib.info()["clips_report"] if r["file"].endswith("odd.bvh")]
    assert not row["kept"] and "--left-leg" in row["why"]
    legs = (("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftTipBase"), ("RightUpLeg", "RightLeg", "RightFoot", "RightTipBase"))
    lib = LibraryBuilder(categories=None, legs=legs).build([f, shipped_clip("dataset-2_walk_normal_001")])
    assert [c.name for c in lib.clips] == ["odd"]          # the Bandai clip has no such joints
    (row,) = [r for r in lib.info()["clips_report"] if r["file"].endswith("dataset-2_walk_normal_001.bvh")]
    assert not row["kept"] and row["why"].startswith("legs: no joint named"), row["why"]
    assert lib.params["legs"] == [list(legs[0]), list(legs[1])]
    assert lib.clips[0].motion.skeleton.legs == m.skeleton.legs


def test_mirrored_library_swaps_turns():
    lib = LibraryBuilder(mirror=True).build([shipped_clip("dataset-2_walk-turn-left_normal_001"), shipped_clip("dataset-2_walk_normal_001")])
    cats = {c.name: c.category for c in lib.clips}
    assert cats["dataset-2_walk-turn-left_normal_001-mirror"] == "turn-right"
    # the Bandai rest frames are not symmetric, but mirroring through one reference pose
    # keeps every bone's twist: mirrored clips mix with the originals, with no pops
    assert lib.params["mirror_mixing"] is True and lib.params["mirror_discrepancy_deg"] < 15
    mixed = [t for t in lib.transitions if lib.clips[t.a].mirrored != lib.clips[t.b].mirrored]
    assert len(mixed) > 20
    from motiongraph.synth import synthesize
    from motiongraph.curves import load_curve
    motion, report = synthesize(lib, load_curve("circle:radius=5"), planner="graph")
    assert report["max_accel_m_s2"] < 100
    used = {lib.clips[n].mirrored for n in range(len(lib.clips)) if lib.clips[n].name in report["clips_used"]}
    assert used == {True, False}               # the walk really goes through both
    # the same blends without the reference pose would twist the limbs round
    from motiongraph.library import _mirror_discrepancy
    import dataclasses
    source = {c.name: c for c in lib.clips if not c.mirrored}
    plain = [dataclasses.replace(c, motion=source[c.name[:-len("-mirror")]].motion.mirror()) if c.mirrored else c
             for c in lib.clips]
    assert _mirror_discrepancy(plain) > 90


def test_the_builder_and_build_params_share_defaults():
    import dataclasses
    import inspect
    from motiongraph.library import build_params
    fields = {f.name: f.default for f in dataclasses.fields(LibraryBuilder)}
    params = inspect.signature(build_params).parameters
    assert set(fields) == set(params)
    for name, p in params.items():
        assert fields[name] == p.default, name
    assert LibraryBuilder().params() == build_params()
    assert LibraryBuilder(categories="walk").categories == ("walk",)          # one named alone, not its letters
    assert LibraryBuilder(categories=["walk", "run"]).params()["categories"] == ["run", "walk"]
    for bad in (5, [1, 2]):
        with pytest.raises(LibraryError, match="LibraryBuilder: categories: expected category names"):
            LibraryBuilder(categories=bad)


@pytest.mark.parametrize("tamper", ["fps", "offset", "units", "footplant_joints", "params", "window"])
def test_saved_library_metadata_is_checksummed(small_library, tmp_path, tamper):
    import json
    import subprocess
    import sys
    from motiongraph.errors import LibraryError
    folder = save(small_library, tmp_path / "lib")
    meta = json.loads((folder / "library.json").read_text())
    if tamper == "fps":
        meta["fps"] = 60.0
    elif tamper == "offset":
        meta["skeleton"]["offsets"][3][1] += 0.05
    elif tamper == "units":
        meta["units"] = ["m", 1.0]
    elif tamper == "footplant_joints":
        meta["footplant_joints"] = meta["footplant_joints"][::-1]
    elif tamper == "params":
        del meta["params"]
    else:
        meta["params"]["window"] = "x"
    (folder / "library.json").write_text(json.dumps(meta))
    with pytest.raises(LibraryError, match="checksum mismatch"):
        load(folder)
    r = subprocess.run([sys.executable, "-m", "motiongraph", "library", "info", str(folder)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_saved_library_parameters_are_validated_even_with_a_valid_checksum(small_library, tmp_path):
    import json
    from motiongraph.errors import LibraryError
    from motiongraph.library import _meta_hash
    folder = save(small_library, tmp_path / "lib")
    meta = json.loads((folder / "library.json").read_text())
    meta["params"]["window"] = "x"
    meta["meta_sha256"] = _meta_hash(meta)
    (folder / "library.json").write_text(json.dumps(meta))
    with pytest.raises(LibraryError, match="'window' is missing or invalid"):
        load(folder)


@pytest.mark.parametrize("bad", [{"window": float("nan")}, {"window": 0.0}, {"separation": float("nan")},
                                 {"threshold": float("nan")}, {"threshold": -0.1}, {"threshold_factor": -1.0},
                                 {"min_loop": -1.0}, {"fps": float("inf")}])
def test_build_parameters_are_checked_before_any_work(bad):
    # a NaN window or separation raised a bare ValueError deep in the search; a negative
    # threshold built a library with no transitions
    from motiongraph.errors import MotionGraphError
    from motiongraph.library import LibraryBuilder
    with pytest.raises(MotionGraphError, match=next(iter(bad))):
        LibraryBuilder(**bad)                   # when the builder is made, before any clip is read


def test_row_blocks_find_the_same_transitions_as_whole_clip_pairs(small_library, monkeypatch):
    """Long clips are searched in row blocks (bounded memory) with a halo of the minima's
    reach: blocks of a few rows give the same transitions and threshold, bit for bit."""
    import motiongraph.graph as G
    lib = small_library
    k = lib.window
    feats = [window_features(c.motion.positions, k, np.arange(lib.skeleton.root, lib.skeleton.num_joints))
             for c in lib.clips]
    thr = G.relative_threshold(feats, min_gap=30)
    whole = G.find_transitions(feats, threshold=thr, separation=8, min_gap=30)
    monkeypatch.setattr(G, "BLOCK_BYTES", 1)          # the fewest rows a block: 4 separations + 8
    assert G.relative_threshold(feats, min_gap=30) == thr
    assert G.find_transitions(feats, threshold=thr, separation=8, min_gap=30) == whole
    assert len(whole) > 50


def test_the_motion_graph_exports_as_graphml_with_the_pruned_part_marked(small_library, tmp_path):
    from motiongraph.cli import main
    out = small_library.write_graph(tmp_path / "g.graphml")
    G = nx.read_graphml(out)
    info = small_library.info()
    kept = small_library.graph()
    assert G.number_of_nodes() == info["nodes"]
    assert sum(d["kept"] for _, d in G.nodes(data=True)) == kept.number_of_nodes()
    trans = [(u, v, d) for u, v, d in G.edges(data=True) if d["kind"] == "transition"]
    assert sum(d["kept"] for *_, d in trans) == info["transitions_kept"]
    # every node is its clip's frames, and the kept ones are the pruned graph's, frame for frame
    assert sum(d["stop"] - d["start"] for _, d in G.nodes(data=True)) == sum(c.num_frames for c in small_library.clips)
    assert sum(d["stop"] - d["start"] for _, d in G.nodes(data=True) if d["kept"]) == info["frames_kept"]
    # a transition edge leaves its clip at from_frame and enters the next at to_frame + 1, at its cost
    by_pair = {(t.a, t.i, t.b, t.j): t.cost for t in small_library.transitions}
    for u, v, d in trans[:50]:
        a, b = G.nodes[u], G.nodes[v]
        assert a["stop"] == d["from_frame"] and b["start"] == d["to_frame"] + 1
        assert d["cost_m"] == pytest.approx(by_pair[(a["clip_index"], d["from_frame"], b["clip_index"], d["to_frame"])])
    # the kept part is strongly connected, as the graph synthesis walks must be
    sub = G.subgraph([n for n, d in G.nodes(data=True) if d["kept"]])
    assert nx.is_strongly_connected(sub)
    folder = save(small_library, tmp_path / "lib")
    assert main(["library", "info", str(folder), "--graph", str(tmp_path / "cli.graphml")]) == 0
    assert nx.read_graphml(tmp_path / "cli.graphml").number_of_nodes() == info["nodes"]
    assert main(["library", "info", str(folder), "--graph", str(tmp_path / "no" / "g.graphml")]) == 2
