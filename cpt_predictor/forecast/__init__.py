"""The modes as forecasts: each decision's trajectory of the target by a driver model fitted to real drivers.

:mod:`.driver_model` rolls the pass and yield drivers (:class:`~cpt_predictor.model.mode_parameters.ModeParameters`)
out from a pair's present state; :mod:`.fit` fits them to observed futures.  No ROS.
"""
