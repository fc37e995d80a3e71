"""The parameters of the mode forecast: the driver model of each decision (issue 17, "modes that forecast").

The two modes a prediction publishes (T's passing and yielding trajectory) are forecasts of what a driver
who has taken that decision does next, by the Intelligent Driver Model (IDM; M. Treiber, A. Hennecke,
D. Helbing, *Congested traffic states in empirical observations and microscopic simulations*, Phys. Rev. E
62, 1805, 2000, eqs. (1)-(2)) started from T's present speed and acceleration
(:mod:`cpt_predictor.forecast.driver_model`).  Its parameters are fitted to what drivers did on the
recordings (:mod:`cpt_predictor.forecast.fit`), the passing ones on the passing tracks and the yielding ones
on the yielding tracks, and stored in the parameter file's optional ``modes`` section
(:mod:`cpt_predictor.model.model_file`).  A file without that section gets :data:`DEFAULT_MODES`, the fit on
DR_USA_Roundabout_FT 000-029 that ``config/cpt_params.yaml`` ships.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields


@dataclass(frozen=True)
class DriverParameters:
    """One decision's IDM driver (eq. (1)-(2) of Treiber et al. 2000) and how fast it leaves its present acceleration.

    * ``desired_speed`` v_0 (m/s) and ``max_accel`` a (m/s^2): the free-road term a [1 - (v / v_0)^4];
    * ``comfort_decel`` b (m/s^2), ``time_headway_s`` T (s) and ``jam_gap_m`` s_0 (m): the interaction term
      -a (s*(v) / gap)^2 with s*(v) = s_0 + max(0, v T + v^2 / (2 sqrt(a b))) towards a standing obstacle
      (only the yield mode has one; the pass mode's are unused);
    * ``relax_time_s`` tau (s): the present acceleration's difference to the model's decays as exp(-t / tau),
      so that the mode starts as constant acceleration does.
    """

    desired_speed: float
    max_accel: float
    relax_time_s: float
    comfort_decel: float = 1.5
    time_headway_s: float = 1.0
    jam_gap_m: float = 2.0


@dataclass(frozen=True)
class Provenance:
    """Where a parameter file (or its ``modes`` section) came from: data, date, the command, its metrics.

    :mod:`cpt_predictor.model.model_file` uses it for the whole file.
    """

    data: str = ""
    date: str = ""
    command: str = ""
    metrics: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ModeParameters:
    """The pass and yield mode drivers and the yield mode's virtual obstacle.

    * ``pass_driver``: drives on freely (no obstacle);
    * ``yield_driver``: drives towards a standing virtual obstacle at ``obstacle_s`` (m along T's path,
      relative to the conflict point: it stops ``jam_gap_m`` before it) until ``release_headway_s`` after the
      interacting vehicle, at constant speed, has left the conflict zone; then drives on freely;
    * ``max_decel`` (m/s^2): no mode brakes harder.
    """

    pass_driver: DriverParameters
    yield_driver: DriverParameters
    obstacle_s: float
    release_headway_s: float
    max_decel: float = 8.0
    provenance: Provenance = field(default_factory=Provenance)


#: Keys of a driver in the parameter file: the pass mode has no obstacle, so no interaction-term keys.
PASS_KEYS = ("desired_speed", "max_accel", "relax_time_s")
YIELD_KEYS = tuple(f.name for f in fields(DriverParameters))
#: (low, high) of each parameter the file and the fit accept (m/s, m/s^2, s, m).
RANGES: dict[str, tuple[float, float]] = {
    "desired_speed": (0.5, 30.0),
    "max_accel": (0.1, 6.0),
    "relax_time_s": (0.05, 10.0),
    "comfort_decel": (0.1, 10.0),
    "time_headway_s": (0.0, 6.0),
    "jam_gap_m": (0.0, 30.0),
    "obstacle_s": (-40.0, 40.0),
    "release_headway_s": (-10.0, 20.0),
    "max_decel": (1.0, 15.0),
}

#: The fit on DR_USA_Roundabout_FT 000-029 that ``config/cpt_params.yaml`` ships (``cpt-predictor fit-modes``;
#: docs/evaluation.md): a parameter file without a ``modes`` section forecasts with these.
DEFAULT_MODES = ModeParameters(
    pass_driver=DriverParameters(desired_speed=7.4116861531868325, max_accel=1.328975072391214,
                                 relax_time_s=1.8174534043332435),
    yield_driver=DriverParameters(desired_speed=5.571832013293542, max_accel=1.2808004686023096,
                                  relax_time_s=1.0626826876428617, comfort_decel=1.5,
                                  time_headway_s=5.355136587531509, jam_gap_m=25.35057748647404),
    obstacle_s=24.90605145802863,
    release_headway_s=-1.739419626229573,
)
