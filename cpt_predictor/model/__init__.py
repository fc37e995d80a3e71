"""The model's maths and its parameters: prospect theory (eqs. CPT, weighting), the decision
(eqs. soft-max), the parameter file.

Below :mod:`cpt_predictor.utility`, which reads :class:`~cpt_predictor.model.model_file.UtilityModel`.
"""
