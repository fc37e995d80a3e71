"""The pair model: a pair's inputs (windows, utilities, zone times) to its prediction, and the decision-level
fit on them.

Above :mod:`cpt_predictor.utility` (it solves the utilities) and :mod:`cpt_predictor.model`.
"""
