#!/usr/bin/env python3
"""Check a map's conflict zones with synthetic vehicles along every lanelet route (and real tracks, if given).

    python scripts/check_map_zones.py MAP.osm [--lead-in M] [--tracks FILE.csv ...] [--quiet]

Prints the zones, every route's approaches (T@zone(s): target on the zone's merging path from s;
I@zone(s): interacting vehicle on its circulating path) and the problems found
(:mod:`cpt_predictor.data.map_check`).  With ``--tracks``: per zone the cases and frames the data
module extracts, and per ring entry the vehicles entering there and how many of them are the target
of a case.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from collections import Counter, defaultdict

import numpy as np


def entering_vehicles(topo, entries, tracks):
    """{entry lanelet id: set of track ids}: each vehicle that drives into the ring, under the entry lanelet it
    was first in (inside its polygon, heading along it within 60 degrees) before its first sample in the ring
    (entry lanelets of neighbouring lanes overlap where they reach the ring)."""
    from matplotlib.path import Path as MplPath

    from cpt_predictor.scene.reference_path import ReferencePath, wrap_angle

    def polygon(ll):
        pts = [[p.x, p.y] for p in ll.leftBound] + [[p.x, p.y] for p in reversed(list(ll.rightBound))]
        return MplPath(np.array(pts))

    layer = topo.lanelet_map.laneletLayer
    xy = np.stack([tracks.x, tracks.y], axis=1)
    ring_in = np.zeros(len(xy), bool)
    for i in topo.ring:
        ring_in |= polygon(layer.get(i)).contains_points(xy)
    in_entry = np.full(len(xy), -1, dtype=np.int64)  # index into entries of the (last listed) entry lanelet
    for k, e in enumerate(entries):
        inside = polygon(layer.get(e)).contains_points(xy)
        _, _, h = ReferencePath(topo._xy[e]).project(xy[inside])
        rows = np.flatnonzero(inside)
        with np.errstate(invalid="ignore"):
            in_entry[rows[np.abs(wrap_angle(tracks.psi_rad[inside] - h)) <= math.radians(60)]] = k
    out = {e: set() for e in entries}
    starts = tracks._track_starts()
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        ring = np.flatnonzero(ring_in[lo:hi])
        if not ring.size:
            continue
        before = np.flatnonzero(in_entry[lo:lo + ring[0]] >= 0)
        if before.size:
            out[entries[int(in_entry[lo + before[0]])]].add(int(tracks.track_id[lo]))
    return out


def entry_arms(topo, entries):
    """{entry lanelet: arm}: an arm is named by the lanelets without predecessor its entry lanelets come from."""
    layer = topo.lanelet_map.laneletLayer
    out = {}
    for e in entries:
        seen, stack, sources = set(), [e], set()
        while stack:
            cur = stack.pop()
            if cur in seen:
                continue
            seen.add(cur)
            prev = [p.id for p in topo.previous(layer.get(cur)) if p.id not in topo.ring]
            if not prev:
                sources.add(cur)
            stack.extend(prev)
        out[e] = "arm " + "+".join(str(i) for i in sorted(sources))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("map")
    ap.add_argument("--tracks", nargs="*", default=[])
    ap.add_argument("--quiet", action="store_true", help="no per-route lines")
    ap.add_argument("--lead-in", type=float, default=0.0,
                    help="synthetic vehicles start this far (m) before each route's first lanelet")
    a = ap.parse_args(argv)
    from cpt_predictor.data import extract_file, frames_from_cases, read_tracks
    from cpt_predictor.data.map_check import check_map, format_report
    from cpt_predictor.scene import Scene
    from cpt_predictor.scene.lanelet_paths import LaneletTopology

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = Scene.from_map(a.map)
    for w in caught:
        print(f"warning: {w.message}")
    rep = check_map(scene.lanelet_map, scene.zones, source=a.map, lead_in=a.lead_in)
    text = format_report(rep)
    if a.quiet:
        text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("    ") or ln.startswith("    merging")
                         or ln.startswith("    circulating") or "problems" in ln or not ln[4:5].isdigit())
    print(text)
    if not a.tracks:
        return 0
    topo = LaneletTopology(scene.lanelet_map)
    arms = entry_arms(topo, rep.entries)
    frames_by_zone: Counter = Counter()
    cases_by_zone: Counter = Counter()
    entering = defaultdict(int)
    paired = defaultdict(int)
    frames_by_entry: Counter = Counter()
    total_frames = 0
    for f in a.tracks:
        ex = extract_file(scene, f)
        fr = frames_from_cases(ex.cases)
        total_frames += len(fr)
        for z in fr.zone_id:
            frames_by_zone[str(z)] += 1
        for c in ex.cases:
            cases_by_zone[c.zone_id] += 1
        targets = {c.target_id for c in ex.cases}
        ent = entering_vehicles(topo, rep.entries, read_tracks(f))
        tf = Counter(int(t) for t in fr.target_id)
        by_arm = defaultdict(set)
        for e, ids in ent.items():
            by_arm[arms[e]] |= ids
        for a_, ids in by_arm.items():
            entering[a_] += len(ids)
            paired[a_] += len(ids & targets)
            frames_by_entry[a_] += sum(tf[i] for i in ids)
    print(f"real data: {len(a.tracks)} files, {sum(cases_by_zone.values())} cases, {total_frames} frames")
    for z in scene.zones:
        print(f"  zone {z.id}: {cases_by_zone[z.id]} cases, {frames_by_zone[z.id]} frames "
              f"({100.0 * frames_by_zone[z.id] / max(total_frames, 1):.1f} %)")
    for a_ in sorted(set(arms.values())):
        n = entering[a_]
        lanes = [e for e in rep.entries if arms[e] == a_]
        print(f"  {a_} (entry lanelets {lanes}): {n} vehicles enter the ring, {paired[a_]} are targets of a case "
              f"({100.0 * paired[a_] / max(n, 1):.0f} %), {frames_by_entry[a_]} frames")
    n, k = sum(entering.values()), sum(paired.values())
    print(f"  all entries: {n} vehicles enter, {k} targets of a case ({100.0 * k / max(n, 1):.0f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
