"""Regenerate library/manifest.json from the clips in library/ (a maintainer's tool).

Run from the repository root: ``python scripts/make_manifest.py``. Categories and styles
come from the file names and the PROVENANCE notes of each source.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import motiongraph as mg

ROOT = Path(__file__).resolve().parent.parent / "library"

SOURCES = {
    "bandai-namco": {
        "licence": "CC BY-NC 4.0",
        "attribution": "Bandai Namco Research Inc., Bandai-Namco-Research-Motiondataset "
                       "(Kobayashi et al., arXiv:2306.08861, 2023)",
    },
    "cmu": {
        "licence": "CMU Graphics Lab Motion Capture Database terms (free for research and "
                   "commercial use; no resale of the data)",
        "attribution": "The data used in this project was obtained from mocap.cs.cmu.edu. "
                       "The database was created with funding from NSF EIA-0196217.",
    },
}

BANDAI_CATEGORY = {"walk": "walk", "walk-turn-left": "turn-left", "walk-turn-right": "turn-right",
                   "run": "run", "dash": "run", "walk-back": "walk-back", "dance-short": "dance"}
CMU = {
    "02_01": ("walk", "subject-02"),
    "12_01": ("walk", "subject-12"),
    "131_01": ("start-stop", "stylised"),
    "131_03": ("hop", "stylised"),
    "01_01": ("jump", "playground"),
}


# The motion graph's transition search covers the clips it always has; the further takes of
# normal-style walks and turns serve the gait family only (steering material; a search
# over all of them would cost 30 times as long).
GRAPH_TAKES = {"walk": 3, "walk-turn-left": 2, "walk-turn-right": 2}


def role(source: str, path: Path) -> str:
    if source != "bandai-namco" or not path.stem.startswith("dataset-2_"):
        return "graph"
    _, content, style, take = path.stem.split("_")
    if style == "normal" and content in GRAPH_TAKES and int(take) > GRAPH_TAKES[content]:
        return "family"
    return "graph"


def describe(source: str, path: Path) -> tuple[str, str]:
    if source == "bandai-namco":
        _, content, style, _take = path.stem.split("_")
        return BANDAI_CATEGORY[content], style
    return CMU[path.stem]


def main() -> int:
    clips = []
    for source in sorted(SOURCES):
        for f in sorted((ROOT / source).glob("*.bvh")):
            m = mg.read_bvh(f)
            category, style = describe(source, f)
            clips.append({
                "file": f"{source}/{f.name}", "source": source, "licence": SOURCES[source]["licence"],
                "category": category, "style": style, "role": role(source, f), "fps": m.fps,
                "units": m.units.name, "frames": m.num_frames, "seconds": round(m.duration, 3),
            })
    manifest = {"format": "motiongraph-library-manifest", "version": 1,
                "sources": SOURCES, "clips": clips}
    (ROOT / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"{len(clips)} clips")
    return 0


if __name__ == "__main__":
    sys.exit(main())
