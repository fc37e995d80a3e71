# One predicted mode of a pair's target T: the trajectory T drives if it takes this decision, and the
# model's probability of that decision. A pair carries one mode per decision ("pass" and "yield").
#
# Units: SI (m, s). Positions are in the frame of the enclosing PairPredictionArray's header.frame_id
# (the map frame). Sample i (0-based) of x, y, s is T's predicted position at the pair's observation
# time (PairPrediction.timestamp_ms) + (i + 1) * dt: the first sample is one step ahead, the present
# position is not repeated (it is PairPrediction.s_target). x, y and s have the same length.

string DECISION_PASS="pass"
string DECISION_YIELD="yield"

# "pass" (T goes through the conflict zone before the interacting vehicle I) or "yield" (T lets I go
# first); one of the DECISION_* constants.
string decision
# Probability of this decision in [0, 1]: the pair's p_pass for "pass", p_yield for "yield".
float64 probability
# Time step between samples (s), > 0.
float64 dt
# Predicted position of T in the map frame (m).
float64[] x
float64[] y
# Predicted signed arc length of T along its reference path (m), relative to the conflict point:
# negative before it, positive past it (the convention of PairPrediction.s_target).
float64[] s
