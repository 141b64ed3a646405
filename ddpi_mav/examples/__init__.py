"""The seed paper's examples (§2.3): plants simulated with scipy to generate data and the model-based answer.

The learner only ever sees the sampled :class:`~ddpi_mav.learn.Trajectory`; the models here are
used to simulate the data and to compute the reference answers. Entry points:
:func:`ddpi_mav.examples.runner.run_linear` and :func:`ddpi_mav.examples.runner.run_nonlinear`.
"""
