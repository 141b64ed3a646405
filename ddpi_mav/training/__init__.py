"""Flight logs -> the position and attitude laws, model-free: the pipeline behind ``ddpi-mav train``.

:func:`ddpi_mav.training.pipeline.train_laws` is the entry point. It fits each loop
(:mod:`~ddpi_mav.training.position`, :mod:`~ddpi_mav.training.attitude`; policy iteration on the realised
input in :mod:`~ddpi_mav.training.realised_fit`, the autopilot path in the
:mod:`~ddpi_mav.training.autopilot_loop` subpackage), refuses what the data do not support
(:mod:`~ddpi_mav.training.checks`) and reports (:mod:`~ddpi_mav.training.reports`); ``--compare-stub``
alone reaches the model-based yardstick (:mod:`~ddpi_mav.training.stub_comparison`).
"""
