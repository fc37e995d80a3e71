"""Small synthetic Lanelet2 maps with known geometry for the scene tests (built with the lanelet2 API)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

W = 3.5  # lane width


class Builder:
    def __init__(self) -> None:
        import lanelet2.core as lc

        self.lc = lc
        self.ids = itertools.count(1000)
        self.lanelets: dict[str, object] = {}
        self.rules: list[object] = []

    def section(self, center, heading: float) -> tuple:
        """A cross-section (left point, right point) at ``center`` across a lane heading ``heading``."""
        c = np.asarray(center, float)
        n = np.array([-np.sin(heading), np.cos(heading)])
        return (self.point(c + 0.5 * W * n), self.point(c - 0.5 * W * n))

    def point(self, xy):
        return self.lc.Point3d(next(self.ids), float(xy[0]), float(xy[1]), 0.0)

    def lanelet(self, name: str, start: tuple, end: tuple, left_mid=(), right_mid=()) -> object:
        left = self.lc.LineString3d(next(self.ids), [start[0], *[self.point(p) for p in left_mid], end[0]],
                                    self.lc.AttributeMap({"type": "line_thin", "subtype": "solid"}))
        right = self.lc.LineString3d(next(self.ids), [start[1], *[self.point(p) for p in right_mid], end[1]],
                                     self.lc.AttributeMap({"type": "line_thin", "subtype": "solid"}))
        ll = self.lc.Lanelet(next(self.ids), left, right,
                             self.lc.AttributeMap({"type": "lanelet", "subtype": "road", "location": "urban",
                                                   "one_way": "yes"}))
        self.lanelets[name] = ll
        return ll

    def rule(self, row: str, yld: str, stop_xy=None) -> object:
        stop = None
        if stop_xy is not None:
            stop = self.lc.LineString3d(next(self.ids), [self.point(p) for p in stop_xy],
                                        self.lc.AttributeMap({"type": "stop_line"}))
        re = self.lc.RightOfWay(next(self.ids) + 50000,
                                self.lc.AttributeMap({"type": "regulatory_element", "subtype": "right_of_way"}),
                                [self.lanelets[row]], [self.lanelets[yld]], stop)
        self.lanelets[row].addRegulatoryElement(re)
        self.lanelets[yld].addRegulatoryElement(re)
        self.rules.append(re)
        return re

    def write(self, path: Path) -> Path:
        import lanelet2
        from lanelet2.io import Origin
        from lanelet2.projection import UtmProjector

        m = self.lc.LaneletMap()
        for ll in self.lanelets.values():
            m.add(ll)
        lanelet2.io.write(str(path), m, UtmProjector(Origin(0.0, 0.0)))
        return path


def merge_map(path: Path) -> tuple[Path, dict[str, int], int]:
    """A straight main road along +x (y = 0) and an on-ramp from the lower left joining it at x = 0.

    main: m0 [-80, -40], m1 [-40, -10], m2 [-10, 0], then o1 [0, 30], o2 [30, 60] (shared);
    ramp: r0 from (-55, -25) to (-20, -10), r1 (yield) from (-20, -10) to (0, 0), both straight.
    The rule: r1 yields to m2; the stop line crosses r1 at x = -5.
    Returns (file, {name: lanelet id}, rule id).
    """
    b = Builder()
    sec = {x: b.section((x, 0.0), 0.0) for x in (-80, -40, -10, 0, 30, 60)}
    b.lanelet("m0", sec[-80], sec[-40])
    b.lanelet("m1", sec[-40], sec[-10])
    b.lanelet("m2", sec[-10], sec[0])
    b.lanelet("o1", sec[0], sec[30])
    b.lanelet("o2", sec[30], sec[60])
    h_ramp = np.arctan2(10.0, 20.0)
    r_start = b.section((-55.0, -25.0), np.arctan2(15.0, 35.0))
    r_mid = b.section((-20.0, -10.0), h_ramp)
    b.lanelet("r0", r_start, r_mid)
    b.lanelet("r1", r_mid, sec[0])
    rule = b.rule("m2", "r1", stop_xy=[(-5.0, -6.0), (-5.0, 1.0)])
    b.write(path)
    return path, {k: v.id for k, v in b.lanelets.items()}, rule.id


def ring_map(path: Path, radius: float = 15.0, n: int = 6) -> tuple[Path, dict[str, int], dict[str, int]]:
    """A counter-clockwise one-lane ring of ``n`` lanelets (ring0 from node 0 to node 1, ...), centred at 0.

    Node k is at angle 2 pi k / n.  Entries: e0 joins at node 0 (from the south-east, after its
    approach a0), e3 joins at node 3 (from the north-west, no approach).  An exit x1 leaves at node 1.
    Rules: e0 yields to ring{n-1} (arriving at node 0), e3 yields to ring2 (arriving at node 3).
    Returns (file, {name: lanelet id}, {"e0": rule id, "e3": rule id}).
    """
    b = Builder()
    ang = [2 * np.pi * k / n for k in range(n)]
    node = [b.section(radius * np.array([np.cos(a), np.sin(a)]), a + np.pi / 2) for a in ang]
    for k in range(n):
        a0, a1 = ang[k], ang[k] + 2 * np.pi / n
        mids = np.linspace(a0, a1, 7)[1:-1]
        rin, rout = radius - 0.5 * W, radius + 0.5 * W
        b.lanelet(f"ring{k}", node[k], node[(k + 1) % n],
                  left_mid=[(rin * np.cos(a), rin * np.sin(a)) for a in mids],
                  right_mid=[(rout * np.cos(a), rout * np.sin(a)) for a in mids])
    # entry e0 towards node 0 = (R, 0), heading north there; comes from the south-east
    p0 = np.array([radius, 0.0])
    e0_start = p0 + np.array([12.0, -22.0])
    h = np.arctan2(*(p0 - e0_start)[::-1])
    s_e0 = b.section(e0_start, h)
    a0_start = b.section(e0_start - 30.0 * np.array([np.cos(h), np.sin(h)]), h)
    b.lanelet("a0", a0_start, s_e0)
    b.lanelet("e0", s_e0, node[0])
    # entry e3 towards node 3 = (-R, 0), heading south there; comes from the north-west
    p3 = np.array([-radius, 0.0])
    e3_start = p3 + np.array([-12.0, 22.0])
    h3 = np.arctan2(*(p3 - e3_start)[::-1])
    b.lanelet("e3", b.section(e3_start, h3), node[3])
    # exit x1 from node 1 outwards
    p1 = radius * np.array([np.cos(ang[1]), np.sin(ang[1])])
    out = p1 + 25.0 * np.array([np.cos(ang[1] + 0.3), np.sin(ang[1] + 0.3)])
    b.lanelet("x1", node[1], b.section(out, ang[1] + 0.3))
    r0 = b.rule(f"ring{n - 1}", "e0")
    r3 = b.rule("ring2", "e3")
    b.write(path)
    return path, {k: v.id for k, v in b.lanelets.items()}, {"e0": r0.id, "e3": r3.id}


def fan_map(path: Path) -> tuple[Path, dict[str, int], int]:
    """A straight main road along +x (y = 0) and a ramp whose yield lanelet fans out into two branches.

    main: m0 [-80, -40], m1 [-40, -10], m2 [-10, 0], then o1 [0, 15], o2 [15, 30], o3 [30, 60];
    ramp: r0 from (-30, -40) to (-15, -20), y (yield) from (-15, -20) to (-10, -13); branch a from there to
    (0, 0) (joins o1), branch b from there straight to (15, 0) (joins o2; 7.8 m from (0, 0)).
    The rule: y yields to m2, stop line across y's end.  Returns (file, {name: lanelet id}, rule id).
    """
    b = Builder()
    sec = {x: b.section((x, 0.0), 0.0) for x in (-80, -40, -10, 0, 15, 30, 60)}
    for name, (x0, x1) in {"m0": (-80, -40), "m1": (-40, -10), "m2": (-10, 0), "o1": (0, 15), "o2": (15, 30),
                           "o3": (30, 60)}.items():
        b.lanelet(name, sec[x0], sec[x1])
    h_ramp = np.arctan2(20.0, 15.0)
    r_start = b.section((-30.0, -40.0), h_ramp)
    r_mid = b.section((-15.0, -20.0), h_ramp)
    fork = b.section((-10.0, -13.0), np.arctan2(7.0, 5.0))
    b.lanelet("r0", r_start, r_mid)
    b.lanelet("y", r_mid, fork)
    b.lanelet("a", fork, sec[0])
    b.lanelet("b", fork, sec[15])
    rule = b.rule("m2", "y", stop_xy=[(-12.5, -11.0), (-7.5, -15.0)])
    b.write(path)
    return path, {k: v.id for k, v in b.lanelets.items()}, rule.id


def junction_map(path: Path) -> tuple[Path, dict[str, int], int]:
    """A four-way junction: a two-way main road along x, a side road from the south that stops and yields.

    Lanes are W = 3.5 m wide, right-hand traffic, the junction box is |x|, |y| <= 7:

    * eastbound y = -1.75: ``e_in`` [-80, -7], ``e_mid`` across, ``e_out`` [7, 80]; ``e_right`` turns right
      into the south leg (arc about (-7, -7), radius 5.25) to ``s_out`` (x = -1.75, southbound, to y = -60);
    * westbound y = +1.75: ``w_in`` [80, 7], ``w_mid`` across, ``w_out`` [-7, -80]; ``w_left`` turns left into
      ``s_out`` (arc about (7, -7), radius 8.75);
    * northbound x = +1.75: ``s_app`` [-60, -30], ``s_in`` [-30, -7] (the yield lanelet, 5.25 m wide at
      y = -18.5: its left bound bulges out to x = -1.75 there), then ``s_straight`` to ``n_out`` (to y = 60),
      ``s_left`` (arc about (-7, -7), radius 8.75) into ``w_out``, ``s_right`` (arc about (7, -7), radius
      5.25) into ``e_out``.

    The rule: ``s_in`` yields to ``w_in`` and ``e_in``, without a stop line of its own; a ``stop_line``
    line string crosses ``s_in`` at y = -8 (it belongs to no rule).  Returns (file, {name: lanelet id},
    rule id).
    """
    import lanelet2.core as lc

    b = Builder()
    east, west, north, south = 0.0, np.pi, np.pi / 2, -np.pi / 2

    def arc(centre, radius, a0, a1, n=24):
        a = np.linspace(a0, a1, n)[1:-1]
        return [(centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)) for t in a]

    sec = {
        "e0": b.section((-80, -1.75), east), "e1": b.section((-7, -1.75), east),
        "e2": b.section((7, -1.75), east), "e3": b.section((80, -1.75), east),
        "w0": b.section((80, 1.75), west), "w1": b.section((7, 1.75), west),
        "w2": b.section((-7, 1.75), west), "w3": b.section((-80, 1.75), west),
        "s0": b.section((1.75, -60), north), "s1": b.section((1.75, -30), north),
        "s2": b.section((1.75, -7), north), "n1": b.section((1.75, 7), north), "n2": b.section((1.75, 60), north),
        "o1": b.section((-1.75, -7), south), "o2": b.section((-1.75, -60), south),
    }
    b.lanelet("e_in", sec["e0"], sec["e1"])
    b.lanelet("e_mid", sec["e1"], sec["e2"])
    b.lanelet("e_out", sec["e2"], sec["e3"])
    b.lanelet("w_in", sec["w0"], sec["w1"])
    b.lanelet("w_mid", sec["w1"], sec["w2"])
    b.lanelet("w_out", sec["w2"], sec["w3"])
    b.lanelet("s_app", sec["s0"], sec["s1"])
    b.lanelet("s_in", sec["s1"], sec["s2"], left_mid=[(0.0, -26.0), (-1.75, -23.0), (-1.75, -14.0), (0.0, -11.0)])
    b.lanelet("s_straight", sec["s2"], sec["n1"])
    b.lanelet("n_out", sec["n1"], sec["n2"])
    b.lanelet("s_out", sec["o1"], sec["o2"])
    b.lanelet("s_left", sec["s2"], sec["w2"], left_mid=arc((-7, -7), 7.0, 0, np.pi / 2),
              right_mid=arc((-7, -7), 10.5, 0, np.pi / 2))
    b.lanelet("s_right", sec["s2"], sec["e2"], left_mid=arc((7, -7), 7.0, np.pi, np.pi / 2),
              right_mid=arc((7, -7), 3.5, np.pi, np.pi / 2))
    b.lanelet("w_left", sec["w1"], sec["o1"], left_mid=arc((7, -7), 7.0, np.pi / 2, np.pi),
              right_mid=arc((7, -7), 10.5, np.pi / 2, np.pi))
    b.lanelet("e_right", sec["e1"], sec["o1"], left_mid=arc((-7, -7), 7.0, np.pi / 2, 0),
              right_mid=arc((-7, -7), 3.5, np.pi / 2, 0))
    re = lc.RightOfWay(next(b.ids) + 50000, lc.AttributeMap({"type": "regulatory_element", "subtype": "right_of_way"}),
                       [b.lanelets["w_in"], b.lanelets["e_in"]], [b.lanelets["s_in"]])
    for name in ("w_in", "e_in", "s_in"):
        b.lanelets[name].addRegulatoryElement(re)
    b.rules.append(re)
    m = lc.LaneletMap()
    for ll in b.lanelets.values():
        m.add(ll)
    m.add(lc.LineString3d(next(b.ids), [b.point((0.0, -8.0)), b.point((3.5, -8.0))],
                          lc.AttributeMap({"type": "stop_line"})))
    import lanelet2
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    lanelet2.io.write(str(path), m, UtmProjector(Origin(0.0, 0.0)))
    return path, {k: v.id for k, v in b.lanelets.items()}, re.id


def drive_route(lanelet_map, ids, route: list[str], speed: float, t0_ms: int, n: int, tid: int) -> dict:
    """A vehicle along the centerlines of ``route`` (lanelet names) at constant speed, 10 Hz."""
    from cpt_predictor.scene.lanelet_paths import chain_xy

    layer = lanelet_map.laneletLayer
    xy = chain_xy([layer.get(ids[name]) for name in route])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    q = np.minimum(speed * 0.1 * np.arange(n), s[-1])
    x, y = np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])
    k = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(xy) - 2)
    h = np.arctan2(*(xy[k + 1] - xy[k]).T[::-1])
    t = t0_ms + 100 * np.arange(n)
    return {"track_id": np.full(n, tid), "frame_id": t // 100, "timestamp_ms": t, "x": x, "y": y,
            "vx": speed * np.cos(h), "vy": speed * np.sin(h), "psi_rad": h}


def track_table(vehicles: list[dict]):
    """A TrackTable of cars from the columns of each vehicle (:func:`drive_route`)."""
    from cpt_predictor.data.tracks import TrackTable

    cols = {k: np.concatenate([v[k] for v in vehicles]) for k in vehicles[0]}
    n = cols["track_id"].shape[0]
    return TrackTable(agent_type=np.array(["car"] * n), length=np.full(n, 4.5), width=np.full(n, 1.8), **cols)
