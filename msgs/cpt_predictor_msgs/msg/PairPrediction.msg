# The prediction for one pair at one conflict zone: will the merging target T pass before the
# interacting vehicle I, or yield to it? Every field of a pair of the node's JSON predictions
# document (schema cpt_predictor/predictions, see cpt_predictor/prediction_document.py), plus the
# conditional probabilities of an ego pair and the predicted modes.
#
# Units: SI (m, s, m/s) unless a name says otherwise (timestamp_ms). Probabilities are in [0, 1].
# Not-a-number: a real-valued field that has no finite value is NaN (the document's null).

string DECISION_PASS="pass"
string DECISION_YIELD="yield"

# The conflict zone (the map's RightOfWay regulatory element, or a reference-path zone). An integer
# zone id is written as its decimal text (the document's zone_id may be a JSON integer).
string zone_id
# Object ids of the merging target T and of the interacting vehicle I (the circulating one), as
# the node knows them: a track id as its decimal text (the document's integer), another input's
# object id as text (e.g. an Autoware UUID), the node's ego_id for the ego vehicle. Strings, so one
# field holds every kind of id.
string target_id
string interacting_id
# Observation time of the pair's frame (ms, ROS time; = header stamp of the array in ms).
int64 timestamp_ms

# P(T passes) and P(T yields) = 1 - p_pass (soft-max over the prospects' values).
float64 p_pass
float64 p_yield
# Prospect values V(pass) and V(yield) of the CPT decision model (utility units, no SI unit).
float64 v_pass
float64 v_yield
# p_Iy: the target's belief that the interacting vehicle yields.
float64 p_interacting_yields
# Time to the conflict point at the present speed (s) of T and of I (60 s when stopped or farther).
float64 ttc_target
float64 ttc_interacting
# Signed arc length to the conflict point along each vehicle's reference path (m): negative before
# it, positive past it.
float64 s_target
float64 s_interacting
# The more probable decision: DECISION_PASS or DECISION_YIELD.
string decision

# Only when the interacting vehicle is the ego vehicle (the AV): P(T passes) if the AV makes plain
# that it yields (p_Iy fixed to 1) and if it makes plain that it continues (p_Iy fixed to 0). NaN for
# every other pair.
float64 p_pass_if_ego_yields
float64 p_pass_if_ego_continues

# The target's predicted trajectories, one per decision ("pass", "yield"), with their probabilities;
# empty when the node does not publish trajectories.
PredictedMode[] modes
