"""The CPT parameter file: a versioned YAML schema, its loader/validator and writer.

Layout (schema ``cpt_predictor/params``, version 4)::

    schema: cpt_predictor/params
    version: 4
    model: interactive    # or paper: the paper's exact model (no interaction section)
    cpt:            # eqs. functional_form_v, functional_form_w, soft-max-1/2
      alpha: 0.9827       # (0, 1]   value-function exponent for gains
      beta: 1.0           # (0, 1]   value-function exponent for losses
      lambda: 1.0         # >= 1     loss aversion
      gamma: 0.6742       # (0, 1]   w+ exponent
      delta: 1.0          # (0, 1]   w- exponent
      u0: 0.0             # reference utility (interactive: offset from the free-driving utility)
      temperature: 1.0    # > 0      soft-max temperature
      weighting: rank_dependent   # or paper_eq12 (docs/model.md, point 1)
      asc_yield: 0.0      # alternative-specific constant added to V(a_y) (0 in the paper)
      lapse: 0.0          # [0, 0.5] trembling-hand rate: Pr(a_p) = lapse / 2 + (1 - lapse) soft-max (0 in the paper)
    utility:        # eq. linear_cost and the case study's features
      features: [speed, acceleration, jerk, proximity]
      theta: [...]        # one weight per feature
      scales: [...]       # one positive scale per feature: phi = exp(-(x / scale)^2)
      v_traffic: 8.0      # m/s, the speed the speed feature rewards
      horizon: 30         # N, steps of the optimal trajectories
      dt: 0.1             # s
      decel_max: 6.0      # m/s^2, braking bound for the forced-braking trajectory
      reaction_time_s: 1.0  # [0, 5] s, interactive: commitment before a failed pass can brake
      lookahead_s: 10.0     # (0, 60] s, interactive: how far ahead zone times and waits are followed
    interaction:    # interactive only (cpt_predictor.model.decision.InteractionParameters)
      wait_weight: -20.0       # <= 0, utility per second of waiting
      occupancy_weight: -60.0  # <= 0, utility per second in the zone within headway_s of I
      headway_s: 7.0           # [0, 60] s, critical headway
      wait_headway_s: 7.0      # [-60, 60] s, T goes this long after I has left the zone
      belief: {intercept: 0, gap: 1, d_target: 0, v_target: 0, d_interacting: 0, v_interacting: 0,
               a_interacting: 0}
      target_zone: line        # line or conflict: where T's part of the conflict zone starts
      noise_stakes: 0.0        # >= 0, state-dependent noise: temperature T + noise_stakes * (range of outcome values)
      inertia: 0.0             # state dependence: utility per m/s^2 of T's acceleration added to V(a_p)
      yield_ttc: 0.0           # utility per second of T's TTC (capped) added to V(a_y): the option value of waiting
      yield_ttc_cap_s: 10.0    # (0, 60] s, the cap of that TTC
    route:          # interactive only; null: no route model (cpt_predictor.model.route.RouteParameters)
      intercept: 0.0           # the exit hazard's coefficients: intercept, gap, speed, near, outward, heading,
      ...                      # between, diverged, passed
      fold: belief             # belief (T's belief: q + (1 - q) p_Iy) or outcome (Pr = q + (1 - q) Pr(a_p))
    modes:          # optional (versions 2, 3): the mode forecast's drivers (cpt_predictor.model.mode_parameters)
      pass: {desired_speed: 7.4, max_accel: 1.3, relax_time_s: 1.8}
      yield: {desired_speed: 5.6, max_accel: 1.3, relax_time_s: 1.1, comfort_decel: 1.5, time_headway_s: 5.4,
              jam_gap_m: 25.4}
      obstacle_s: 24.9         # the yield mode's virtual obstacle (m from the conflict point)
      release_headway_s: -1.7  # it stands until this long after I has left the zone
      max_decel: 8.0
      provenance: {data: ..., date: ..., command: ..., metrics: {}}
    provenance:
      data: ...           # what it was trained on
      date: ...           # ISO date
      command: ...        # the command that produced it, with no path of the machine
                          # (cpt_predictor.model.portable_command)
      metrics: {}         # name -> number

Version 1 (no ``model``, ``asc_yield``, ``reaction_time_s``, ``lookahead_s``, ``interaction``) still loads, as
the paper's model; version 2 (no ``lapse``, ``a_interacting``, ``target_zone``, ``noise_stakes``, ``inertia``,
``route``) loads with the values that give its model (0, 0, ``line``, 0, 0, none); version 3 (no ``yield_ttc``,
``yield_ttc_cap_s``) loads with 0 and 10 (no TTC yield constant: version 3's model); files are written as version 4.
``modes`` is optional in versions 2 to 4 (a file without it forecasts with
:data:`~cpt_predictor.model.mode_parameters.DEFAULT_MODES`, :func:`mode_parameters`) and is written only when the
model has it.

Loading uses ``yaml.safe_load``.  Every key is required, unknown keys are rejected (a typo
must not silently fall back to a default), and each value is checked against its range; the
error names the key, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cpt_predictor.model.decision import TARGET_ZONES, CptParameters, InteractionParameters, Weighting
from cpt_predictor.model.mode_parameters import (
    DEFAULT_MODES,
    PASS_KEYS,
    RANGES,
    YIELD_KEYS,
    DriverParameters,
    ModeParameters,
    Provenance,
)
from cpt_predictor.model.route import ROUTE_FOLDS, RouteParameters

SCHEMA_NAME = "cpt_predictor/params"
SCHEMA_VERSION = 4
#: Versions this build reads (1: the paper's model only, without the keys version 2 added; 2, 3: without the keys
#: the next versions added, which then take the values that reproduce that version's model).
READABLE_VERSIONS = (1, 2, 3, 4)
MODEL_KINDS = ("paper", "interactive")
KNOWN_FEATURES = ("speed", "acceleration", "jerk", "proximity")


class ModelFileError(ValueError):
    """A parameter file that cannot be used; the message says which key and why."""


@dataclass(frozen=True)
class UtilityModel:
    """The linear utility u = theta^T sum_k phi_k (eq. linear_cost) and its trajectory settings."""

    features: tuple[str, ...] = KNOWN_FEATURES
    theta: tuple[float, ...] = (1.0, 1.0, 1.0, -1.0)
    scales: tuple[float, ...] = (5.0, 2.0, 2.0, 10.0)
    v_traffic: float = 8.0
    horizon: int = 30
    dt: float = 0.1
    decel_max: float = 6.0
    #: the interactive model's commitment time before a failed pass can brake (s) and lookahead of its
    #: wait / zone-sharing times (s); unused by the paper's model
    reaction_time_s: float = 1.0
    lookahead_s: float = 10.0
    #: ``paper``: the three Assumption-2 utilities of the paper; ``interactive``: the outcome trajectories of
    #: :mod:`cpt_predictor.utility.outcomes` (let I go first, commitment, zone sharing)
    outcomes: str = "paper"


@dataclass(frozen=True)
class ModelFile:
    """A loaded, validated parameter file.

    ``interaction`` None is the paper's model (preset ``paper``); otherwise the interactive model
    (preset ``interactive``, ``utility.outcomes == "interactive"``).
    """

    cpt: CptParameters
    utility: UtilityModel
    provenance: Provenance
    interaction: InteractionParameters | None = None
    #: the interacting vehicle's route model (:mod:`cpt_predictor.model.route`); None: every interacting
    #: vehicle is taken to reach the conflict point (version 2's model)
    route: RouteParameters | None = None
    #: the mode forecast's parameters (the optional ``modes`` section; None: not in the file)
    modes: ModeParameters | None = None

    @property
    def kind(self) -> str:
        """``paper`` or ``interactive``."""
        return "paper" if self.interaction is None else "interactive"


# --- validation helpers -------------------------------------------------------------------


def _number(section: dict[str, Any], key: str, where: str) -> float:
    val = section[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
        raise ModelFileError(f"{where}.{key} = {val!r} must be a finite number")
    return float(val)


def _in_range(
    section: dict[str, Any], key: str, where: str, lo: float | None, hi: float | None, lo_open: bool, text: str
) -> float:
    val = _number(section, key, where)
    ok = True
    if lo is not None:
        ok = val > lo if lo_open else val >= lo
    if hi is not None:
        ok = ok and val <= hi
    if not ok:
        raise ModelFileError(f"{where}.{key} = {val!r} is outside its allowed range {text}")
    return val


def _section(doc: dict[str, Any], name: str, keys: tuple[str, ...]) -> dict[str, Any]:
    sec = doc[name]
    if not isinstance(sec, dict):
        raise ModelFileError(f"{name} must be a mapping, got {type(sec).__name__}")
    _check_keys(sec, keys, name)
    return sec


def _check_keys(mapping: dict[str, Any], keys: tuple[str, ...], where: str) -> None:
    missing = [k for k in keys if k not in mapping]
    if missing:
        raise ModelFileError(f"missing key {where + '.' if where else ''}{missing[0]}")
    unknown = [k for k in mapping if k not in keys]
    if unknown:
        raise ModelFileError(f"unknown key {where + '.' if where else ''}{unknown[0]} (allowed: {', '.join(keys)})")


_TOP_KEYS = ("schema", "version", "cpt", "utility", "provenance")
_CPT_KEYS = ("alpha", "beta", "lambda", "gamma", "delta", "u0", "temperature", "weighting")
_UTILITY_KEYS = ("features", "theta", "scales", "v_traffic", "horizon", "dt", "decel_max")
_PROVENANCE_KEYS = ("data", "date", "command", "metrics")
# version 2 adds these (``interaction`` only for the interactive model)
_TOP_KEYS_V2 = ("schema", "version", "model", "cpt", "utility", "provenance")
_CPT_KEYS_V2 = (*_CPT_KEYS, "asc_yield")
_UTILITY_KEYS_V2 = (*_UTILITY_KEYS, "reaction_time_s", "lookahead_s")
_INTERACTION_KEYS = ("wait_weight", "occupancy_weight", "headway_s", "wait_headway_s", "belief")
_BELIEF_KEYS = ("intercept", "gap", "d_target", "v_target", "d_interacting", "v_interacting")
# version 3 adds these (``route`` only for the interactive model; null: no route model)
_CPT_KEYS_V3 = (*_CPT_KEYS_V2, "lapse")
_INTERACTION_KEYS_V3 = (*_INTERACTION_KEYS, "target_zone", "noise_stakes", "inertia")
_BELIEF_KEYS_V3 = (*_BELIEF_KEYS, "a_interacting")
_ROUTE_KEYS = (*RouteParameters.coefficient_names(), "fold")
# version 4 adds these (the TTC yield constant, issue 19)
_INTERACTION_KEYS_V4 = (*_INTERACTION_KEYS_V3, "yield_ttc", "yield_ttc_cap_s")


def parse_model(doc: Any) -> ModelFile:
    """The :class:`ModelFile` of an already-parsed YAML document, validated."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"the document must be a mapping, got {type(doc).__name__}")
    if doc.get("schema") != SCHEMA_NAME:
        raise ModelFileError(f"schema = {doc.get('schema')!r}, expected {SCHEMA_NAME!r}")
    version = doc.get("version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise ModelFileError(f"version = {version!r} is not supported (this build reads "
                             f"{', '.join(map(str, READABLE_VERSIONS))})")
    v3 = version >= 3
    v2 = version >= 2
    kind = doc.get("model", "paper") if v2 else "paper"
    if kind not in MODEL_KINDS:
        raise ModelFileError(f"model = {kind!r} is outside its allowed range {{{', '.join(MODEL_KINDS)}}}")
    interactive_keys = ("interaction", "route") if v3 else ("interaction",)
    top = _TOP_KEYS_V2 + (interactive_keys if kind == "interactive" else ()) if v2 else _TOP_KEYS
    _check_keys({k: v for k, v in doc.items() if not (v2 and k == "modes")}, top, "")

    c = _section(doc, "cpt", _CPT_KEYS_V3 if v3 else _CPT_KEYS_V2 if v2 else _CPT_KEYS)
    unit = (0.0, 1.0, True, "(0, 1]")
    weighting = c["weighting"]
    if weighting not in {w.value for w in Weighting}:
        raise ModelFileError(
            f"cpt.weighting = {weighting!r} is outside its allowed range "
            f"{{{', '.join(w.value for w in Weighting)}}}"
        )
    cpt = CptParameters(
        alpha=_in_range(c, "alpha", "cpt", *unit),
        beta=_in_range(c, "beta", "cpt", *unit),
        lam=_in_range(c, "lambda", "cpt", 1.0, None, False, "[1, inf)"),
        gamma=_in_range(c, "gamma", "cpt", *unit),
        delta=_in_range(c, "delta", "cpt", *unit),
        u0=_number(c, "u0", "cpt"),
        temperature=_in_range(c, "temperature", "cpt", 0.0, None, True, "(0, inf)"),
        weighting=Weighting(weighting),
        asc_yield=_number(c, "asc_yield", "cpt") if v2 else 0.0,
        lapse=_in_range(c, "lapse", "cpt", 0.0, 0.5, False, "[0, 0.5]") if v3 else 0.0,
    )

    u = _section(doc, "utility", _UTILITY_KEYS_V2 if v2 else _UTILITY_KEYS)
    features = u["features"]
    if not isinstance(features, list) or not features or any(f not in KNOWN_FEATURES for f in features):
        raise ModelFileError(
            f"utility.features = {features!r} must be a non-empty list drawn from {list(KNOWN_FEATURES)}"
        )
    if len(set(features)) != len(features):
        raise ModelFileError(f"utility.features = {features!r} names a feature twice")
    vectors = {}
    for key in ("theta", "scales"):
        vec = u[key]
        if not isinstance(vec, list) or len(vec) != len(features):
            raise ModelFileError(f"utility.{key} = {vec!r} must be a list of {len(features)} numbers (one per feature)")
        items = {str(i): x for i, x in enumerate(vec)}
        if key == "scales":
            vectors[key] = tuple(
                _in_range(items, str(i), f"utility.{key}", 0.0, None, True, "(0, inf)") for i in range(len(vec))
            )
        else:
            vectors[key] = tuple(_number(items, str(i), f"utility.{key}") for i in range(len(vec)))
    horizon = u["horizon"]
    if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 2:
        raise ModelFileError(f"utility.horizon = {horizon!r} is outside its allowed range: an integer >= 2")
    utility = UtilityModel(
        features=tuple(features),
        theta=vectors["theta"],
        scales=vectors["scales"],
        v_traffic=_in_range(u, "v_traffic", "utility", 0.0, None, False, "[0, inf) m/s"),
        horizon=horizon,
        dt=_in_range(u, "dt", "utility", 0.0, 1.0, True, "(0, 1] s"),
        decel_max=_in_range(u, "decel_max", "utility", 0.0, None, True, "(0, inf) m/s^2"),
        reaction_time_s=_in_range(u, "reaction_time_s", "utility", 0.0, 5.0, False, "[0, 5] s") if v2 else 1.0,
        lookahead_s=_in_range(u, "lookahead_s", "utility", 0.0, 60.0, True, "(0, 60] s") if v2 else 10.0,
        outcomes=kind,
    )
    interaction = _interaction(doc["interaction"], version) if kind == "interactive" else None
    route = _route(doc["route"]) if kind == "interactive" and v3 else None

    pv = _section(doc, "provenance", _PROVENANCE_KEYS)
    metrics = pv["metrics"]
    if not isinstance(metrics, dict):
        raise ModelFileError(f"provenance.metrics = {metrics!r} must be a mapping of name -> number")
    provenance = Provenance(
        data=str(pv["data"]),
        date=str(pv["date"]),
        command=str(pv["command"]),
        metrics={str(k): _number(metrics, k, "provenance.metrics") for k in metrics},
    )
    modes = _modes(doc["modes"]) if v2 and "modes" in doc else None
    return ModelFile(cpt=cpt, utility=utility, provenance=provenance, interaction=interaction, route=route,
                     modes=modes)


_MODES_KEYS = ("pass", "yield", "obstacle_s", "release_headway_s", "max_decel", "provenance")


def _range_text(key: str) -> str:
    lo, hi = RANGES[key]
    return f"[{lo:g}, {hi:g}]"


def _modes(sec: Any) -> ModeParameters:
    """The optional ``modes`` section (versions 2 to 4): :class:`.mode_parameters.ModeParameters`."""
    if not isinstance(sec, dict):
        raise ModelFileError(f"modes must be a mapping, got {type(sec).__name__}")
    _check_keys(sec, _MODES_KEYS, "modes")

    def ranged(section: dict[str, Any], key: str, where: str) -> float:
        lo, hi = RANGES[key]
        return _in_range(section, key, where, lo, hi, False, _range_text(key))

    drivers = {}
    for name, keys in (("pass", PASS_KEYS), ("yield", YIELD_KEYS)):
        d = sec[name]
        if not isinstance(d, dict):
            raise ModelFileError(f"modes.{name} must be a mapping, got {type(d).__name__}")
        _check_keys(d, keys, f"modes.{name}")
        drivers[name] = DriverParameters(**{k: ranged(d, k, f"modes.{name}") for k in keys})
    pv = sec["provenance"]
    if not isinstance(pv, dict):
        raise ModelFileError(f"modes.provenance must be a mapping, got {type(pv).__name__}")
    _check_keys(pv, _PROVENANCE_KEYS, "modes.provenance")
    metrics = pv["metrics"]
    if not isinstance(metrics, dict):
        raise ModelFileError(f"modes.provenance.metrics = {metrics!r} must be a mapping of name -> number")
    return ModeParameters(
        pass_driver=drivers["pass"],
        yield_driver=drivers["yield"],
        obstacle_s=ranged(sec, "obstacle_s", "modes"),
        release_headway_s=ranged(sec, "release_headway_s", "modes"),
        max_decel=ranged(sec, "max_decel", "modes"),
        provenance=Provenance(data=str(pv["data"]), date=str(pv["date"]), command=str(pv["command"]),
                                  metrics={str(k): _number(metrics, k, "modes.provenance.metrics") for k in metrics}),
    )


def mode_parameters(model: ModelFile) -> ModeParameters:
    """The mode forecast's parameters of ``model``: its ``modes`` section, or the shipped fit without one."""
    return model.modes if model.modes is not None else DEFAULT_MODES


def modes_to_dict(modes: ModeParameters) -> dict[str, Any]:
    """The ``modes`` section of a parameter file (the inverse of the loader's)."""
    pv = modes.provenance
    return {
        "pass": {k: float(getattr(modes.pass_driver, k)) for k in PASS_KEYS},
        "yield": {k: float(getattr(modes.yield_driver, k)) for k in YIELD_KEYS},
        "obstacle_s": float(modes.obstacle_s),
        "release_headway_s": float(modes.release_headway_s),
        "max_decel": float(modes.max_decel),
        "provenance": {"data": pv.data, "date": pv.date, "command": pv.command,
                       "metrics": {k: float(v) for k, v in pv.metrics.items()}},
    }


def _interaction(sec: Any, version: int = SCHEMA_VERSION) -> InteractionParameters:
    """The ``interaction`` section of an interactive model (version 2, or 3 and 4 with their added keys)."""
    if not isinstance(sec, dict):
        raise ModelFileError(f"interaction must be a mapping, got {type(sec).__name__}")
    v3, v4 = version >= 3, version >= 4
    _check_keys(sec, _INTERACTION_KEYS_V4 if v4 else _INTERACTION_KEYS_V3 if v3 else _INTERACTION_KEYS, "interaction")
    belief = sec["belief"]
    if not isinstance(belief, dict):
        raise ModelFileError(f"interaction.belief must be a mapping, got {type(belief).__name__}")
    belief_keys = _BELIEF_KEYS_V3 if v3 else _BELIEF_KEYS
    _check_keys(belief, belief_keys, "interaction.belief")
    b = {k: _number(belief, k, "interaction.belief") for k in belief_keys}
    extra: dict[str, Any] = {}
    if v3:
        zone = sec["target_zone"]
        if zone not in TARGET_ZONES:
            raise ModelFileError(f"interaction.target_zone = {zone!r} is outside its allowed range "
                                 f"{{{', '.join(TARGET_ZONES)}}}")
        extra = {"target_zone": zone,
                 "noise_stakes": _in_range(sec, "noise_stakes", "interaction", 0.0, None, False, "[0, inf)"),
                 "inertia": _number(sec, "inertia", "interaction")}
    if v4:
        extra.update(yield_ttc=_number(sec, "yield_ttc", "interaction"),
                     yield_ttc_cap_s=_in_range(sec, "yield_ttc_cap_s", "interaction", 0.0, 60.0, True, "(0, 60] s"))
    return InteractionParameters(
        wait_weight=_in_range(sec, "wait_weight", "interaction", None, 0.0, False, "(-inf, 0]"),
        occupancy_weight=_in_range(sec, "occupancy_weight", "interaction", None, 0.0, False, "(-inf, 0]"),
        headway_s=_in_range(sec, "headway_s", "interaction", 0.0, 60.0, False, "[0, 60] s"),
        wait_headway_s=_in_range(sec, "wait_headway_s", "interaction", -60.0, 60.0, False, "[-60, 60] s"),
        **{f"belief_{k}": v for k, v in b.items()},
        **extra,
    )


def _route(sec: Any) -> RouteParameters | None:
    """The ``route`` section (version 3): the exit hazard's coefficients and ``fold``; null: none."""
    if sec is None:
        return None
    if not isinstance(sec, dict):
        raise ModelFileError(f"route must be a mapping or null, got {type(sec).__name__}")
    _check_keys(sec, _ROUTE_KEYS, "route")
    if sec["fold"] not in ROUTE_FOLDS:
        raise ModelFileError(f"route.fold = {sec['fold']!r} is outside its allowed range {{{', '.join(ROUTE_FOLDS)}}}")
    return RouteParameters(**{k: _number(sec, k, "route") for k in RouteParameters.coefficient_names()},
                           fold=sec["fold"])


def load_model(path: str | Path) -> ModelFile:
    """Load and validate a parameter file; :class:`ModelFileError` names the file and the problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the parameter file: {exc.strerror or exc}") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ModelFileError(f"{path}: not valid YAML: {exc}") from exc
    try:
        return parse_model(doc)
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: {exc}") from None


def model_to_dict(model: ModelFile) -> dict[str, Any]:
    """The YAML document of a :class:`ModelFile` (the inverse of :func:`parse_model`)."""
    c, u, pv = model.cpt, model.utility, model.provenance
    doc: dict[str, Any] = {
        "schema": SCHEMA_NAME,
        "version": SCHEMA_VERSION,
        "model": model.kind,
        "cpt": {
            "alpha": float(c.alpha),
            "beta": float(c.beta),
            "lambda": float(c.lam),
            "gamma": float(c.gamma),
            "delta": float(c.delta),
            "u0": float(c.u0),
            "temperature": float(c.temperature),
            "weighting": Weighting(c.weighting).value,
            "asc_yield": float(c.asc_yield),
            "lapse": float(c.lapse),
        },
        "utility": {
            "features": list(u.features),
            "theta": [float(x) for x in u.theta],
            "scales": [float(x) for x in u.scales],
            "v_traffic": float(u.v_traffic),
            "horizon": int(u.horizon),
            "dt": float(u.dt),
            "decel_max": float(u.decel_max),
            "reaction_time_s": float(u.reaction_time_s),
            "lookahead_s": float(u.lookahead_s),
        },
    }
    if model.interaction is not None:
        i = model.interaction
        doc["interaction"] = {
            "wait_weight": float(i.wait_weight),
            "occupancy_weight": float(i.occupancy_weight),
            "headway_s": float(i.headway_s),
            "wait_headway_s": float(i.wait_headway_s),
            "belief": {k: float(getattr(i, f"belief_{k}")) for k in _BELIEF_KEYS_V3},
            "target_zone": str(i.target_zone),
            "noise_stakes": float(i.noise_stakes),
            "inertia": float(i.inertia),
            "yield_ttc": float(i.yield_ttc),
            "yield_ttc_cap_s": float(i.yield_ttc_cap_s),
        }
        r = model.route
        doc["route"] = None if r is None else {**{k: float(getattr(r, k)) for k in RouteParameters.coefficient_names()},
                                               "fold": str(r.fold)}
    if model.modes is not None:
        doc["modes"] = modes_to_dict(model.modes)
    doc["provenance"] = {
        "data": pv.data,
        "date": pv.date,
        "command": pv.command,
        "metrics": {k: float(v) for k, v in pv.metrics.items()},
    }
    return doc


def save_model(model: ModelFile, path: str | Path) -> None:
    """Write a parameter file (validated first, so a written file always loads)."""
    doc = model_to_dict(model)
    parse_model(doc)
    Path(path).write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")


#: The shipped parameter file of each kind of scene (``ConflictZone.kind``; a map of both kinds: the roundabouts').
SHIPPED_BY_KIND = {"roundabout": "cpt_params.yaml", "junction": "cpt_params_junction.yaml", "mixed": "cpt_params.yaml"}


def default_model_path(kind: str = "roundabout") -> Path:
    """The shipped parameter file for a scene of ``kind``: ``config/cpt_params.yaml`` for roundabouts (and a map of
    both kinds), ``config/cpt_params_junction.yaml`` for junctions (source tree or installed share/)."""
    if kind not in SHIPPED_BY_KIND:
        raise ModelFileError(f"no shipped model for scenes of kind {kind!r} (kinds: {', '.join(SHIPPED_BY_KIND)})")
    return _shipped(SHIPPED_BY_KIND[kind])


def paper_model_path() -> Path:
    """The shipped preset ``paper``: the paper's exact model, ``config/cpt_params_paper.yaml``."""
    return _shipped("cpt_params_paper.yaml")


def _shipped(name: str) -> Path:
    source_tree = Path(__file__).resolve().parents[2]  # cpt_predictor/model/model_file.py -> the checkout
    candidates = [source_tree / "config" / name]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("cpt_predictor")) / "config" / name)
    except Exception:  # noqa: BLE001 - not in a ROS workspace: the source tree is all there is
        pass
    for c in candidates:
        if c.is_file():
            return c
    raise ModelFileError(f"cannot find the shipped config/{name}; pass --model PARAMS.yaml")
