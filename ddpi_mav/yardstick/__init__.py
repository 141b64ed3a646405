"""The model-based yardstick: what the learned gains should be where the model is known (the stub's TRUE parameters).

The learner never imports this package; ``ddpi-mav train --compare-stub``
(:mod:`ddpi_mav.training.stub_comparison`), the tests and the tools do. :mod:`~.realised_loops`: the
discounted-ARE laws of the realised loops; :mod:`~.commanded_loop`: the commanded formulation's optimum on
the augmented plant; :mod:`~.px4_inner_loop`: the stub's px4-profile attitude loop linearised and projected;
:mod:`~.stub_params`: loading the stub's parameters.
"""
