"""``cpt-predictor plot-scene``: draw a map's conflict zones (reference paths, conflict points) and one case in s(t).

The left panel shows the map's lanelet centerlines (grey), every zone's merging path (solid) and
circulating path (dashed) in the zone's colour, with dots every 10 m of s (hollow where s < 0,
i.e. before the conflict point), the stop line position and the labelled conflict point.  With
``--tracks`` and ``--case`` a second panel shows the two vehicles' Frenet s over time (like the
paper's Fig. 5): the target on the merging path, the interacting vehicle on the circulating path.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``plot-scene``."""
    parser.add_argument("map", nargs="?", help="Lanelet2 OSM map (zones from its RightOfWay rules)")
    parser.add_argument("--scene", help="YAML scene file instead of (or with lanelet ids on) the map")
    parser.add_argument("--origin", nargs=2, type=float, default=(0.0, 0.0), metavar=("LAT", "LON"),
                        help="projection origin of the map (default 0 0, as the INTERACTION maps)")
    parser.add_argument("-o", "--output", default="out/scene.png", help="PNG file to write (default out/scene.png)")
    parser.add_argument("--tracks", help="INTERACTION track file (CSV) for the s(t) panel")
    parser.add_argument("--case", help="TARGET_ID:INTERACTING_ID, or 'auto' for the first extracted yield case")
    parser.add_argument("--zone", help="zone of the case (default: the zone where the pair is found)")
    parser.add_argument("--dpi", type=int, default=110)


def run(args: argparse.Namespace) -> int:
    """Build the scene, draw it, write the PNG, print what was drawn."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpt_predictor.scene import Scene

    if args.scene:
        scene = Scene.from_yaml(args.scene, map_path=args.map, origin=tuple(args.origin) if args.map else None)
    elif args.map:
        scene = Scene.from_map(args.map, origin=tuple(args.origin))
    else:
        raise ValueError("give a map (OSM) or --scene YAML")
    if bool(args.tracks) != bool(args.case):
        raise ValueError("--tracks and --case go together")

    case = _case(scene, args) if args.tracks else None
    if case is None:
        fig, ax_map = plt.subplots(figsize=(9, 8))
        ax_s = None
    else:
        fig, (ax_map, ax_s) = plt.subplots(1, 2, figsize=(17, 8), gridspec_kw={"width_ratios": [1.15, 1]})
    _draw_scene(ax_map, scene)
    if case is not None:
        _draw_case(ax_map, ax_s, scene, case)
    fig.tight_layout()
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=args.dpi)
    plt.close(fig)
    print(f"{out}: {len(scene.zones)} zones from {scene.source}")
    for z in scene.zones:
        stop = "none" if z.stop_line_s is None else f"{z.stop_line_s:.2f}"
        print(f"  {z.id}: conflict point ({z.point[0]:.2f}, {z.point[1]:.2f}), merging {z.merging.s_start:.1f}.."
              f"{z.merging.s_end:.1f} m, circulating {z.circulating.s_start:.1f}..{z.circulating.s_end:.1f} m, "
              f"stop line s {stop}")
    if case is not None:
        print(f"  case: zone {case['zone'].id}, target {case['target']} / interacting {case['interacting']}, "
              f"label {case['label']}")
    return 0


def _colours(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(i % cmap.N) for i in range(n)]


def _draw_scene(ax, scene) -> None:
    import numpy as np

    if scene.lanelet_map is not None:
        from cpt_predictor.scene.lanelet_paths import centerline_xy

        for ll in scene.lanelet_map.laneletLayer:
            for bound in (ll.leftBound, ll.rightBound):
                b = np.array([[p.x, p.y] for p in bound])
                ax.plot(b[:, 0], b[:, 1], color="0.88", lw=0.6, zorder=1)
            c = centerline_xy(ll)
            ax.plot(c[:, 0], c[:, 1], color="0.6", lw=0.8, zorder=2)
        import lanelet2

        for reg in scene.lanelet_map.regulatoryElementLayer:
            if isinstance(reg, lanelet2.core.RightOfWay) and reg.stopLine is not None:
                b = np.array([[p.x, p.y] for p in reg.stopLine])
                ax.plot(b[:, 0], b[:, 1], color="0.25", lw=0.8, ls=":", zorder=2)
            ax.annotate("", xy=c[-1], xytext=c[-2], arrowprops={"arrowstyle": "->", "color": "0.6", "lw": 0.8},
                        zorder=2)
    for z, col in zip(scene.zones, _colours(len(scene.zones)), strict=True):
        for role, ls in (("merging", "-"), ("circulating", "--")):
            p = z.path(role)
            ax.plot(p.xy[:, 0], p.xy[:, 1], ls, color=col, lw=2.0 if role == "merging" else 1.4, alpha=0.85,
                    zorder=3)
            ticks = np.arange(np.ceil(p.s_start / 10) * 10, p.s_end + 1e-9, 10.0)
            pts = p.point_at(ticks)
            neg = ticks < 0
            ax.scatter(pts[neg, 0], pts[neg, 1], s=14, facecolors="none", edgecolors=[col], zorder=4, lw=0.9)
            ax.scatter(pts[~neg, 0], pts[~neg, 1], s=14, color=[col], zorder=4)
            start = p.point_at(p.s_start)
            ax.annotate(f"{p.s_start:.0f}", start, fontsize=6, color=col, xytext=(2, 2), textcoords="offset points")
        if z.stop_line_s is not None:
            sp = z.merging.point_at(z.stop_line_s)
            h = float(z.merging.heading_at(z.stop_line_s))
            n = 2.0 * np.array([-np.sin(h), np.cos(h)])
            ax.plot([sp[0] - n[0], sp[0] + n[0]], [sp[1] - n[1], sp[1] + n[1]], color="k", lw=2.2, zorder=5)
        ax.scatter([z.point[0]], [z.point[1]], marker="X", s=90, color=col, edgecolors="k", zorder=6)
    # one label per conflict point (zones can share one, e.g. two entry lanes joining the ring together)
    groups: dict[tuple[float, float], list] = {}
    for z, col in zip(scene.zones, _colours(len(scene.zones)), strict=True):
        groups.setdefault((round(float(z.point[0]), 0), round(float(z.point[1]), 0)), []).append((z, col))
    for members in groups.values():
        z, col = members[0]
        text = " / ".join(m.id.replace("rule_", "") for m, _ in members)
        ax.annotate(text, z.point, fontsize=8, weight="bold", color=col, xytext=(5, -11), textcoords="offset points",
                    zorder=7, bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": col, "alpha": 0.8})
    x0, y0, x1, y1 = scene.bounds(margin=5.0)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{len(scene.zones)} conflict zones: merging path solid, circulating dashed; "
                 "X conflict point (s = 0),\nhollow dots every 10 m before it (s < 0), filled after; black bar: "
                 "stop_line_s on the merging path (map's stop lines dotted)", fontsize=9)


def _case(scene, args) -> dict:
    """The pair to draw: explicit ids (projected with the scene API) or the first extracted yield case."""
    from pathlib import Path

    import numpy as np

    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.scene.assignment import assign_along_track

    tracks = read_tracks(args.tracks)
    if args.case == "auto":
        from cpt_predictor.data.cases import extract_cases

        zones = [scene.zone(args.zone)] if args.zone else scene.zones
        sub = type(scene)(zones, scene.lanelet_map, scene.source)
        cases = extract_cases(sub, tracks, Path(args.tracks).name)
        if not cases:
            raise ValueError(f"{args.tracks}: no interaction case found")
        # the yield case with the longest history (most informative figure), else the longest case
        pick = max(cases, key=lambda c: (not c.label_pass, len(c.t_ms)))
        tid, iid, zone = pick.target_id, pick.interacting_id, scene.zone(pick.zone_id)
    else:
        try:
            tid, iid = (int(v) for v in args.case.split(":"))
        except ValueError as exc:
            raise ValueError(f"--case must be TARGET_ID:INTERACTING_ID or auto, got {args.case!r}") from exc
        zone = scene.zone(args.zone) if args.zone else None
    known = {int(i) for i in tracks.track_ids()}
    for i in (tid, iid):
        if i not in known:
            raise ValueError(f"{args.tracks}: no track {i}")
    tr_t, tr_i = tracks.track(tid), tracks.track(iid)
    params = _assignment_params()
    proj = {}
    for zc in [zone] if zone is not None else scene.zones:
        on_t, s_t, _ = assign_along_track(zc.merging, np.column_stack((tr_t.x, tr_t.y)), tr_t.psi_rad,
                                          params["merging"])
        on_i, s_i, _ = assign_along_track(zc.circulating, np.column_stack((tr_i.x, tr_i.y)), tr_i.psi_rad,
                                          params["circulating"])
        proj[zc.id] = (int(on_t.sum()) * int(on_i.sum()), zc, (on_t, s_t), (on_i, s_i))
    score, zone, (on_t, s_t), (on_i, s_i) = max(proj.values(), key=lambda v: v[0])
    if score == 0:
        raise ValueError(f"tracks {tid} and {iid} are not on the merging / circulating path of one zone")

    def arrival(t, on, s) -> float:
        k = np.flatnonzero(on[:-1] & on[1:] & (s[:-1] < 0) & (s[1:] >= 0))
        if not len(k):
            return np.inf
        k = k[0]
        return float(t[k] + (t[k + 1] - t[k]) * (-s[k] / (s[k + 1] - s[k])))

    ta = arrival(tr_t.timestamp_ms, on_t, s_t)
    ia = arrival(tr_i.timestamp_ms, on_i, s_i)
    label = "pass" if ta < ia else "yield" if np.isfinite(ia) else "?"
    if args.case == "auto":
        label = "pass" if pick.label_pass else "yield"  # the case extraction's own label
    return {"zone": zone, "target": tid, "interacting": iid, "label": label, "file": args.tracks,
            "T": (tr_t, on_t, s_t, ta), "I": (tr_i, on_i, s_i, ia)}


def _assignment_params() -> dict:
    """Path-assignment tolerances per role: those of the case extraction when available."""
    from cpt_predictor.scene.assignment import AssignmentParams

    try:
        from cpt_predictor.data.cases import CaseParams
    except ImportError:
        return {"merging": AssignmentParams(), "circulating": AssignmentParams()}
    cp = CaseParams()
    return {"merging": cp.assignment("merging"), "circulating": cp.assignment("circulating")}


def _draw_case(ax_map, ax_s, scene, case) -> None:
    import numpy as np

    zone = case["zone"]
    t0 = min(case["T"][0].timestamp_ms[0], case["I"][0].timestamp_ms[0])
    for key, col, name in (("T", "tab:red", "target (merging)"), ("I", "tab:blue", "interacting (circulating)")):
        tr, on, s, t_arr = case[key]
        vid = case["target" if key == "T" else "interacting"]
        ax_map.plot(tr.x, tr.y, color=col, lw=1.0, alpha=0.9, zorder=8)
        ax_map.plot(tr.x[on], tr.y[on], ".", color=col, ms=2.5, zorder=8)
        t = (tr.timestamp_ms - t0) / 1000.0
        s_on = np.where(on, s, np.nan)
        ax_s.plot(t, s_on, color=col, lw=1.8, label=f"{name}: track {vid}")
        if np.isfinite(t_arr):
            ax_s.axvline((t_arr - t0) / 1000.0, color=col, ls=":", lw=1)
    ax_s.axhline(0.0, color="k", lw=1)
    ax_s.text(ax_s.get_xlim()[0], 0.5, " conflict point (s = 0)", fontsize=8, va="bottom")
    if zone.stop_line_s is not None:
        ax_s.axhline(zone.stop_line_s, color="k", ls="--", lw=0.8)
        ax_s.text(ax_s.get_xlim()[0], zone.stop_line_s + 0.5, " stop line (merging path)", fontsize=8, va="bottom")
    ax_s.set_xlabel("time (s) from the first sample of the pair")
    ax_s.set_ylabel("s (m) on own reference path, relative to the conflict point")
    ax_s.set_ylim(-max(zone.merging.s_origin, zone.circulating.s_origin) - 5, 25)
    ax_s.grid(alpha=0.3)
    ax_s.legend(loc="upper left", fontsize=8)
    ax_s.set_title(f"{case['file'].split('/')[-1]}, zone {zone.id}: target {case['target']} vs interacting "
                   f"{case['interacting']} -> {case['label']}\n(samples on the path; dotted: arrival at s = 0)",
                   fontsize=9)
