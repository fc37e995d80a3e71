"""The traffic of a synthetic scenario: vehicles on a synthetic map whose merging drivers pass or yield.

Traffic
    Vehicles appear at each source lanelet (the roundabout's approaches, or the merge's main road
    and ramp) as Poisson arrivals (``arrival_rate`` per source and second; a vehicle waits while
    its spawn point is occupied), pick a route uniformly among the source's destinations (no
    U-turns), and drive the lanelet centerlines with the ACC model
    (:mod:`~cpt_predictor.simulate.drivers`) at a desired speed drawn from
    N(speed_mean, speed_std) clipped to [speed_min, speed_max].
    Single lane everywhere, no overtaking.  Rows are written at 10 Hz: ``frame_id`` from 1,
    ``timestamp_ms = DT_MS * frame_id`` (100 ms), ``agent_type`` car, x/y the vehicle centre on the
    centerline, ``psi_rad`` the path heading, vx/vy the map-frame velocity.

Pairs and decisions
    For each conflict zone (RightOfWay rule) a *target* T is a vehicle on the yield lanelet's path
    within ``decision_distance`` (30 m) of the conflict point, and at least
    ``MIN_STOP_LINE_LEAD_M`` (20 m) before the stop line (35.5 m on the merge map, whose stop line
    is 15.5 m before the conflict point).  A circulating vehicle C is *coming* when it is on a
    priority lanelet within ``circulating_range`` (50 m) of the conflict point and either its time
    to the conflict point is at most ``coming_horizon_s`` (6 s) or it is within ``near_range``
    (10 m) of the zone's clearance point (so that a slow or stopped car near the zone counts).
    The first sample at which a (T, C) pair satisfies both is its *decision moment*; the pair is
    then classified once (``kind`` in ``decisions.csv``):

    * ``forced_order``: single-lane order decides (the target T queues behind already yields to C;
      or T yields to a car behind C, or passes a car ahead of C);
    * ``forced_target`` / ``forced_interacting``: giving way would take T (to stop before the
      stop line) or C (to be a safe gap short of the conflict point when T gets there) more than
      ``decision_decel`` (3.5 m/s^2): the one for whom it is easier gives way;
    * ``forced_turn``: C has already let a target pass at this zone, so the next ones yield to it
      (zipper; without it a waiting ring car, whose TTC is large, lets every entrant in and the
      ring locks up);
    * ``forced_blocked``: a slow vehicle (< 3 m/s) is within 12 m past the conflict point, so
      there is no room to merge into: T yields (do not enter a blocked junction);
    * ``sampled``: otherwise Pr(pass) = the decision model on the pair's last 1 s (10 samples) of
      s and speed of both (:class:`~cpt_predictor.simulate.drivers.PairWindow`), and the choice
      is a Bernoulli draw.

    A passing target keeps its speed or accelerates towards its desired speed and goes first; the
    circulating vehicle slows only as far as needed to be ``(L_T + L_C)/2 + 2 m + 0.6 s * v``
    short of the conflict point, with its front behind the zone's clearance point, when the target
    gets there (circulating cars never slow for merging ones otherwise).  A yielding target slows
    so as not to pass the stop line before C has reached the conflict point plus
    ``clear_margin_s`` (1 s), stopping there if C is late, then follows C.  Pr(pass) is recorded
    for forced pairs too.  Outcomes follow the decision: a passing target reaches the conflict
    point first, a yielding one after C.  Vehicles in no pair are the decision-free traffic.

Determinism
    All randomness comes from ``numpy.random.default_rng(seed)``, spawned into one stream for the
    traffic and one for the decisions, so a seed fixes the output files byte for byte.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cpt_predictor.pair.window import DT_MS, WINDOW
from cpt_predictor.simulate.drivers import (
    DriverParams,
    PairWindow,
    ProbPass,
    acc_acceleration,
    deceleration_to_delay,
    time_to_reach,
)
from cpt_predictor.simulate.map_builder import ConflictZoneSpec, SyntheticMap, routing_graph
from cpt_predictor.simulate.route_path import RoutePath, route_paths

#: Output sample period (s): the INTERACTION recordings' (:data:`~cpt_predictor.pair.window.DT_MS`).
DT = DT_MS / 1000.0
#: Strongest braking any driver applies (m/s^2); decisions are only sampled where 3.5 suffices.
MAX_DECEL = 8.0
#: Cars look this far ahead for a leader (m).
LOOKAHEAD_M = 120.0
#: Length (m) after a diverge over which the two branches overlap (vehicles on both count for following).
DIVERGE_OVERLAP_M = 10.0
#: Time headway (s) a yielding circulating vehicle keeps behind the merging one at the conflict point.
YIELD_HEADWAY_S = 0.6
#: The decision moment is at least this far (m) before the stop line, whatever ``decision_distance`` says.
MIN_STOP_LINE_LEAD_M = 20.0
#: A conflict zone is blocked while a vehicle slower than BLOCKED_SPEED_MPS is within BLOCKED_RANGE_M past it.
BLOCKED_RANGE_M = 12.0
BLOCKED_SPEED_MPS = 3.0
#: Speed floor (m/s) when predicting another vehicle's arrival time.
V_PREDICT_MIN = 0.5
KINDS = ("roundabout", "merge")
PASS, YIELD = "pass", "yield"

@dataclass(frozen=True)
class ScenarioConfig:
    """Parameters of one generated scenario (see the module docstring)."""

    kind: str = "roundabout"
    duration_s: float = 300.0
    seed: int = 0
    arrival_rate: float = 0.07
    priority_arrival_rate: float | None = None
    max_vehicles: int | None = None
    speed_mean: float = 8.5
    speed_std: float = 0.8
    speed_min: float = 6.5
    speed_max: float = 11.0
    decision_distance: float = 30.0
    coming_horizon_s: float = 6.0
    circulating_range: float = 50.0
    near_range: float = 10.0
    decision_decel: float = 3.5
    clear_margin_s: float = 1.0
    history_samples: int = WINDOW

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}: expected one of {', '.join(KINDS)}")
        positive = ("duration_s", "arrival_rate", "speed_mean", "decision_distance", "coming_horizon_s")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0")
        if self.priority_arrival_rate is not None and not self.priority_arrival_rate > 0:
            raise ValueError(f"priority_arrival_rate = {self.priority_arrival_rate!r} must be > 0")
        if not 0 < self.speed_min <= self.speed_max:
            raise ValueError(f"need 0 < speed_min ({self.speed_min}) <= speed_max ({self.speed_max})")
        if self.history_samples < 3:
            raise ValueError(f"history_samples = {self.history_samples} must be >= 3")
        if self.max_vehicles is not None and self.max_vehicles < 1:
            raise ValueError(f"max_vehicles = {self.max_vehicles} must be >= 1")


@dataclass
class DecisionRecord:
    """One (target, interacting) pair: the ground truth of ``decisions.csv``.

    ``kind`` is ``sampled`` (drawn from the model) or one of the ``forced_*`` reasons of the
    module docstring (no choice: order, turn, blocked zone or physics);
    ``p_pass`` is the model's Pr(pass) at the decision moment (for forced pairs too);
    s/v are the last sample of the decision window; ``*_arrival_ms`` the timestamps at which each
    vehicle's centre first reached the conflict point (-1 if not within the scenario).
    """

    target_id: int
    interacting_id: int
    zone_id: int
    frame_id: int
    timestamp_ms: int
    kind: str
    decision: str
    p_pass: float
    s_target: float
    v_target: float
    s_interacting: float
    v_interacting: float
    stop_line_s: float
    target_arrival_ms: int = -1
    interacting_arrival_ms: int = -1


class ZoneRole(NamedTuple):
    """How a vehicle's route meets a conflict zone."""

    #: True: the route takes the zone's yield lanelet (a target); False: its right-of-way lanelet into the merge.
    merging: bool
    #: Arc position (m) of the zone's conflict point along the route.
    conflict_pos: float


class _Vehicle:
    """One simulated car: its route, driver, state and history (one sample per frame from its first)."""

    __slots__ = (
        "id",
        "route",
        "params",
        "pos",
        "v",
        "a",
        "lane_idx",
        "roles",
        "first_frame",
        "pos_hist",
        "v_hist",
        "source",
    )

    def __init__(self, vid: int, route: RoutePath, params: DriverParams, frame: int, source: int,
                 roles: dict[int, ZoneRole]) -> None:
        self.id = vid
        self.route = route
        self.params = params
        self.pos = 0.0
        self.v = params.desired_speed
        self.a = 0.0
        self.lane_idx = 0
        self.roles = roles  # zone index -> how the route meets it
        self.first_frame = frame
        self.pos_hist: list[float] = []
        self.v_hist: list[float] = []
        self.source = source

    def s(self, zone: int) -> float:
        """Signed distance (m) past zone ``zone``'s conflict point (negative before it)."""
        return self.pos - self.roles[zone].conflict_pos


def _zone_roles(route: RoutePath, synthetic: SyntheticMap) -> dict[int, ZoneRole]:
    """Per zone index the route meets: as a target (its yield lanelet) or a circulating car (into the merge)."""
    roles = {}
    ids = route.lanelet_ids
    for zi, z in enumerate(synthetic.zones):
        if z.yield_lanelet_id in ids:
            roles[zi] = ZoneRole(True, route.end_of(z.yield_lanelet_id))
        elif z.right_of_way_lanelet_id in ids:
            i = ids.index(z.right_of_way_lanelet_id)
            if i + 1 < len(ids) and ids[i + 1] == z.merge_lanelet_id:
                roles[zi] = ZoneRole(False, route.end_of(z.right_of_way_lanelet_id))
    return roles


def _arrival_times(rng: np.random.Generator, rate: float, duration: float) -> list[float]:
    n = int(rate * duration * 3 + 20)
    t = np.cumsum(rng.exponential(1.0 / rate, size=n))
    return [float(x) for x in t[t < duration]]


def _driver(rng: np.random.Generator, cfg: ScenarioConfig) -> DriverParams:
    v0 = float(np.clip(rng.normal(cfg.speed_mean, cfg.speed_std), cfg.speed_min, cfg.speed_max))
    return DriverParams(
        desired_speed=v0,
        max_accel=float(rng.uniform(1.2, 2.0)),
        comfortable_decel=2.0,
        min_gap=2.0,
        time_headway=float(rng.uniform(1.0, 1.6)),
        length=round(float(rng.uniform(4.2, 4.9)), 2),
        width=round(float(rng.uniform(1.7, 1.95)), 2),
    )


#: A pair's key: (target id, interacting id, zone index).
PairId = tuple[int, int, int]


class Traffic:
    """One scenario's traffic, a frame at a time (:meth:`step`): spawn, record, decide new pairs, move.

    All randomness comes from two streams spawned from the seed, one for the traffic (arrivals,
    drivers, routes) and one for the sampled decisions, drawn in a fixed order.
    """

    def __init__(self, cfg: ScenarioConfig, smap: SyntheticMap, prob_pass: ProbPass) -> None:
        """The empty scenario on ``smap``: routes, arrival times, no vehicle yet."""
        self.cfg, self.smap, self.prob_pass = cfg, smap, prob_pass
        graph = routing_graph(smap.lanelet_map)
        self.paths = {src: route_paths(smap.lanelet_map, graph, src, smap.routes[src]) for src in smap.sources}
        self.siblings = {
            route: _route_siblings(route, graph, smap.lanelet_map)
            for by_sink in self.paths.values()
            for route in by_sink.values()
        }
        self.rng_traffic, self.rng_decision = np.random.default_rng(cfg.seed).spawn(2)
        rates = {
            src: (cfg.priority_arrival_rate or 2.0 * cfg.arrival_rate)
            if src in smap.priority_lanelets
            else cfg.arrival_rate
            for src in smap.sources
        }
        #: Per source lanelet, the arrival times (s) still to spawn.
        self.pending = {src: _arrival_times(self.rng_traffic, rates[src], cfg.duration_s) for src in smap.sources}
        self.active: list[_Vehicle] = []
        self.finished: list[_Vehicle] = []
        self.active_ids: set[int] = set()
        self.last_spawned: dict[int, _Vehicle] = {}
        #: Per source, a driver whose spawn point was occupied: it spawns first when there is room.
        self.waiting: dict[int, DriverParams] = {}
        #: Pairs decided and not yet resolved: their decision (pass | yield) and vehicles.
        self.relations: dict[PairId, str] = {}
        self.pair_vehicles: dict[PairId, tuple[_Vehicle, _Vehicle]] = {}
        #: (circulating vehicle, zone index) where it let a target pass.
        self.gave_way: set[tuple[int, int]] = set()
        self.records: list[DecisionRecord] = []
        self.next_id = 1

    def step(self, frame: int) -> None:
        """Advance by one frame (DT s)."""
        self._spawn(frame)
        for veh in self.active:  # the state of this frame
            veh.pos_hist.append(veh.pos)
            veh.v_hist.append(veh.v)
        for zi, zone in enumerate(self.smap.zones):
            self._decide_new_pairs(frame, zi, zone)
        self._move(self._accelerations())

    def _spawn(self, frame: int) -> None:
        """Vehicles whose arrival time has come enter at their source, if there is room."""
        cfg, t = self.cfg, frame * DT
        for src in self.smap.sources:
            queue = self.pending[src]
            while queue and queue[0] <= t:
                if cfg.max_vehicles is not None and self.next_id > cfg.max_vehicles:
                    queue.clear()
                    break
                params = self.waiting.pop(src, None) or _driver(self.rng_traffic, cfg)
                prev = self.last_spawned.get(src)
                prev_here = prev is not None and prev.id in self.active_ids
                need = params.length + params.min_gap + params.desired_speed * 1.0
                if prev_here and prev.pos - (prev.params.length + params.length) / 2 < need:
                    self.waiting[src] = params  # the spawn point is occupied: this driver waits
                    break
                queue.pop(0)
                sinks = self.smap.routes[src]
                sink = sinks[int(self.rng_traffic.integers(len(sinks)))] if len(sinks) > 1 else sinks[0]
                route = self.paths[src][sink]
                veh = _Vehicle(self.next_id, route, params, frame, src, _zone_roles(route, self.smap))
                if prev_here:
                    veh.v = min(veh.v, prev.v + 1.0)
                self.next_id += 1
                self.active.append(veh)
                self.active_ids.add(veh.id)
                self.last_spawned[src] = veh

    def _candidates(self, zi: int, zone: ConflictZoneSpec) -> tuple[list, list, bool]:
        """(targets, circulating cars, blocked) of a zone: each (s, vehicle), the nearest to the conflict point
        first; ``blocked``: a car stands just past the conflict point."""
        cfg, K = self.cfg, self.cfg.history_samples
        decision_distance = max(cfg.decision_distance, MIN_STOP_LINE_LEAD_M - zone.stop_line_s)
        targets, circs = [], []
        blocked = False
        for veh in self.active:
            role = veh.roles.get(zi)
            if role is None or len(veh.pos_hist) < K:
                continue
            s = veh.pos - role.conflict_pos
            if s >= 0.0:
                blocked = blocked or (s <= BLOCKED_RANGE_M and veh.v < BLOCKED_SPEED_MPS)
                continue
            if role.merging:
                if s >= -decision_distance:
                    targets.append((s, veh))
            elif veh.route.lanelet_ids[veh.lane_idx] in self.smap.priority_lanelets and s >= -cfg.circulating_range:
                ttc = -s / veh.v if veh.v > 0.1 else math.inf
                if ttc <= cfg.coming_horizon_s or -s <= cfg.near_range - zone.priority_clear_s:
                    circs.append((s, veh))
        targets.sort(key=lambda x: -x[0])
        circs.sort(key=lambda x: -x[0])
        return targets, circs, blocked

    def _decide_new_pairs(self, frame: int, zi: int, zone: ConflictZoneSpec) -> None:
        """Each new (target, circulating car) pair of the zone gets its decision: forced, or sampled from Pr(pass)."""
        targets, circs, blocked = self._candidates(zi, zone)
        if not targets or not circs:
            return
        K = self.cfg.history_samples
        prev_t = None
        for s_t, tv in targets:
            for ci, (s_c, cv) in enumerate(circs):
                key = (tv.id, cv.id, zi)
                if key in self.relations:
                    continue
                decision, kind = _classify(self.cfg, zone, tv, s_t, cv, s_c, zi, prev_t, circs, ci, self.relations)
                if decision is None and (cv.id, zi) in self.gave_way:
                    decision, kind = YIELD, "forced_turn"  # C already let one target in here
                if decision is None and blocked:
                    decision, kind = YIELD, "forced_blocked"  # no room past the conflict point
                window = PairWindow(
                    s_target=np.asarray(tv.pos_hist[-K:]) - tv.roles[zi].conflict_pos,
                    v_target=np.asarray(tv.v_hist[-K:]),
                    s_interacting=np.asarray(cv.pos_hist[-K:]) - cv.roles[zi].conflict_pos,
                    v_interacting=np.asarray(cv.v_hist[-K:]),
                    stop_line_s=zone.stop_line_s,
                    dt=DT,
                )
                p = float(self.prob_pass(window))
                if not 0.0 <= p <= 1.0:
                    raise ValueError(f"the decision model returned Pr(pass) = {p!r}, outside [0, 1]")
                if decision is None:
                    decision = PASS if self.rng_decision.random() < p else YIELD
                    kind = "sampled"
                self.relations[key] = decision
                self.pair_vehicles[key] = (tv, cv)
                if decision == PASS:
                    self.gave_way.add((cv.id, zi))
                self.records.append(
                    DecisionRecord(
                        target_id=tv.id,
                        interacting_id=cv.id,
                        zone_id=zone.regulatory_element_id,
                        frame_id=frame + 1,
                        timestamp_ms=(frame + 1) * DT_MS,
                        kind=kind,
                        decision=decision,
                        p_pass=p,
                        s_target=float(s_t),
                        v_target=float(tv.v),
                        s_interacting=float(s_c),
                        v_interacting=float(cv.v),
                        stop_line_s=float(zone.stop_line_s),
                    )
                )
            prev_t = tv

    def _accelerations(self) -> dict[int, float]:
        """Per vehicle id: car following, then braked by its pairs' decisions (a resolved pair is dropped)."""
        cfg, zones = self.cfg, self.smap.zones
        by_lanelet: dict[int, list[_Vehicle]] = {}
        for veh in self.active:
            by_lanelet.setdefault(veh.route.lanelet_ids[veh.lane_idx], []).append(veh)
        accel = {}
        for veh in self.active:
            accel[veh.id] = _following_acceleration(veh, by_lanelet, self.siblings)
        done_keys = []
        for key, decision in self.relations.items():
            tv, cv = self.pair_vehicles[key]
            zi = key[2]
            s_t, s_c = tv.s(zi), cv.s(zi)
            if decision == YIELD:
                if s_c >= 0.0 or s_t >= 0.0:
                    done_keys.append(key)
                    continue
                distance = zones[zi].stop_line_s - tv.params.length / 2 - s_t
                t_clear = -s_c / max(cv.v, V_PREDICT_MIN) + cfg.clear_margin_s + DT
                b = deceleration_to_delay(tv.v, t_clear, distance)
                accel[tv.id] = min(accel[tv.id], -b)
            else:
                if s_t >= 0.0 or s_c >= 0.0:
                    done_keys.append(key)
                    continue
                gap = _yield_gap(tv, cv, zones[zi])
                # T's arrival predicted with its present acceleration (it may be following someone)
                t_arrive = time_to_reach(-s_t, tv.v, max(tv.a, 0.0), tv.params.desired_speed) + DT
                b = deceleration_to_delay(cv.v, t_arrive, -s_c - gap)
                accel[cv.id] = min(accel[cv.id], -b)
        for key in done_keys:
            del self.relations[key]
            del self.pair_vehicles[key]
        return accel

    def _move(self, accel: dict[int, float]) -> None:
        """Integrate one step (ballistic, speed floored at 0); a vehicle at its route's end is finished."""
        still = []
        for veh in self.active:
            a = float(np.clip(accel[veh.id], -MAX_DECEL, veh.params.max_accel))
            veh.a = a
            v_new = veh.v + a * DT
            if v_new < 0.0:
                veh.pos += veh.v * veh.v / (2.0 * -a) if a < 0 else 0.0
                veh.v = 0.0
            else:
                veh.pos += 0.5 * (veh.v + v_new) * DT
                veh.v = v_new
            if veh.pos >= veh.route.length:
                self.finished.append(veh)
                self.active_ids.discard(veh.id)
                continue
            veh.lane_idx = veh.route.lanelet_index_at(veh.pos)
            still.append(veh)
        self.active = still

    def finish(self) -> tuple[object, list[DecisionRecord], list[int]]:
        """(the tracks of every vehicle, a TrackTable; the decisions with the arrival times at the conflict
        points; every vehicle id)."""
        from cpt_predictor.data.tracks import TrackTable

        vehicles = sorted(self.finished + self.active, key=lambda v: v.id)
        tracks = _track_table(vehicles, TrackTable)
        _fill_arrivals(self.records, vehicles, self.smap)
        return tracks, self.records, [v.id for v in vehicles]


def _classify(
    cfg: ScenarioConfig,
    zone: ConflictZoneSpec,
    tv: _Vehicle,
    s_t: float,
    cv: _Vehicle,
    s_c: float,
    zi: int,
    prev_t: _Vehicle | None,
    circs: Sequence[tuple[float, _Vehicle]],
    ci: int,
    relations: dict[PairId, str],
) -> tuple[str | None, str]:
    """(decision, forced_* reason) when the pair has no choice, else (None, "") for a sampled decision."""
    # single-lane order: T cannot overtake the target ahead of it, C cannot overtake the ring car ahead
    if prev_t is not None and relations.get((prev_t.id, cv.id, zi)) == YIELD:
        return YIELD, "forced_order"
    for cj, (_, other) in enumerate(circs):
        r = relations.get((tv.id, other.id, zi))
        if cj > ci and r == YIELD:  # T yields to a car behind C, so also to C
            return YIELD, "forced_order"
        if cj < ci and r == PASS:  # T passes a car ahead of C, so also C
            return PASS, "forced_order"
    # physics: the braking each needs to give way; a choice only if both need at most decision_decel
    t_c = -s_c / max(cv.v, V_PREDICT_MIN) + cfg.clear_margin_s
    stop_distance = zone.stop_line_s - tv.params.length / 2 - s_t
    b_t = deceleration_to_delay(tv.v, t_c, stop_distance) if stop_distance > 0.0 else math.inf
    hold_distance = -s_c - _yield_gap(tv, cv, zone)
    t_a = time_to_reach(-s_t, tv.v, tv.params.max_accel, tv.params.desired_speed)
    b_c = deceleration_to_delay(cv.v, t_a, hold_distance) if hold_distance > 0.0 else math.inf
    if b_t <= cfg.decision_decel and b_c <= cfg.decision_decel:
        return None, ""
    if b_t <= b_c:
        return YIELD, "forced_interacting"  # the circulating car cannot (or less easily) give way
    return PASS, "forced_target"  # the target can no longer stop in time


def _yield_gap(tv: _Vehicle, cv: _Vehicle, zone: ConflictZoneSpec) -> float:
    """How far short of the conflict point a circulating vehicle's centre must be when a passing
    target gets there: the centre-to-centre length plus the IDM gap it would keep behind it, and
    at least enough to keep its front behind the zone's clearance point."""
    follow = (tv.params.length + cv.params.length) / 2 + cv.params.min_gap + YIELD_HEADWAY_S * cv.v
    return max(follow, cv.params.length / 2 - zone.priority_clear_s + 1.0)


def _following_acceleration(veh: _Vehicle, by_lanelet: dict[int, list[_Vehicle]], siblings: dict) -> float:
    """ACC acceleration behind the nearest vehicle ahead on the vehicle's own route.

    Just past a diverge the two branches still overlap, so a vehicle whose rear is within
    ``DIVERGE_OVERLAP_M`` of the start of a branch the route does not take also counts as ahead.
    """
    route = veh.route
    best_gap = math.inf
    leader = None
    for j in range(veh.lane_idx, len(route.lanelet_ids)):
        base = route.lanelet_start[j] - veh.pos
        if base > LOOKAHEAD_M:
            break
        for lid, overlap_only in ((route.lanelet_ids[j], False), *((sib, True) for sib in siblings[route][j])):
            for other in by_lanelet.get(lid, ()):
                if other is veh:
                    continue
                p = other.pos - other.route.lanelet_start[other.lane_idx]
                if overlap_only and p - other.params.length / 2 > DIVERGE_OVERLAP_M:
                    continue
                d = base + p
                if 0.0 < d < best_gap:
                    best_gap = d
                    leader = other
        if leader is not None:
            break
    if leader is None:
        return acc_acceleration(veh.v, math.inf, 0.0, 0.0, veh.params)
    gap = best_gap - (veh.params.length + leader.params.length) / 2
    return acc_acceleration(veh.v, gap, leader.v, leader.a, veh.params)


def _route_siblings(route: RoutePath, graph: object, lanelet_map: object) -> list[tuple[int, ...]]:
    """Per route lanelet, the other successors of the previous lanelet (branches not taken)."""
    out: list[tuple[int, ...]] = [()]
    for prev, cur in zip(route.lanelet_ids[:-1], route.lanelet_ids[1:], strict=True):
        succ = graph.following(lanelet_map.laneletLayer[prev])
        out.append(tuple(int(s.id) for s in succ if int(s.id) != cur))
    return out


def _track_table(vehicles: Sequence[_Vehicle], table_cls: type) -> object:
    cols: dict[str, list[np.ndarray]] = {
        c: [] for c in ("track_id", "frame_id", "x", "y", "vx", "vy", "psi_rad", "length", "width")
    }
    for veh in vehicles:
        pos = np.asarray(veh.pos_hist)
        v = np.asarray(veh.v_hist)
        n = pos.size
        xy = veh.route.point_at(pos)
        psi = veh.route.heading_at(pos)
        frames = veh.first_frame + 1 + np.arange(n)
        cols["track_id"].append(np.full(n, veh.id))
        cols["frame_id"].append(frames)
        cols["x"].append(xy[:, 0])
        cols["y"].append(xy[:, 1])
        cols["vx"].append(v * np.cos(psi))
        cols["vy"].append(v * np.sin(psi))
        cols["psi_rad"].append(psi)
        cols["length"].append(np.full(n, veh.params.length))
        cols["width"].append(np.full(n, veh.params.width))
    arr = {k: (np.concatenate(c) if c else np.empty(0)) for k, c in cols.items()}
    frame_id = arr["frame_id"].astype(np.int64)
    return table_cls(
        track_id=arr["track_id"].astype(np.int64),
        frame_id=frame_id,
        timestamp_ms=frame_id * DT_MS,
        agent_type=np.full(frame_id.size, "car"),
        x=arr["x"],
        y=arr["y"],
        vx=arr["vx"],
        vy=arr["vy"],
        psi_rad=arr["psi_rad"],
        length=arr["length"],
        width=arr["width"],
    )


def _fill_arrivals(records: list[DecisionRecord], vehicles: Sequence[_Vehicle], smap: SyntheticMap) -> None:
    by_id = {v.id: v for v in vehicles}
    zone_index = {z.regulatory_element_id: i for i, z in enumerate(smap.zones)}
    for r in records:
        zi = zone_index[r.zone_id]
        for attr, vid in (("target_arrival_ms", r.target_id), ("interacting_arrival_ms", r.interacting_id)):
            veh = by_id[vid]
            s = np.asarray(veh.pos_hist) - veh.roles[zi].conflict_pos
            hit = np.nonzero(s >= 0.0)[0]
            setattr(r, attr, int((veh.first_frame + 1 + hit[0]) * DT_MS) if hit.size else -1)
