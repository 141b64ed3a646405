"""The position loop learned through the autopilot's attitude loop (``--inner autopilot``, the commanded formulation).

One entry point: :func:`ddpi_mav.training.autopilot_loop.position_law.fit_position_commanded`. Its parts:
:mod:`~.pieces` (the data), :mod:`~.inner_model` (the inner loop identified from them), :mod:`~.consistency`
and :mod:`~.instruments` (estimate errors), :mod:`~.fit` (policy iteration per axis) and :mod:`~.stability`
(the learned law closed on the identified inner loop).
"""
