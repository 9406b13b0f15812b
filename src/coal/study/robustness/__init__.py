"""The robustness study: which conclusions of Sec. V survive every reading of the paper.

The roles of do-mpc's ``sampling`` package, one module each:

* :mod:`~coal.study.robustness.space`: the planner. A space file
  (``config/sweep/*.yaml``, validated with the packaged ``sweep.schema.yaml``)
  and its design;
* :mod:`~coal.study.robustness.sweep`: the sampler. Table I, the errors and the
  claims' margins at every point;
* :mod:`~coal.study.robustness.points`: the data handler, the one owner of
  ``points.csv`` (columns, writer, reader, merge);
* the analysis: :mod:`~coal.study.robustness.sets` (the consistent sets and
  what they pin down), :mod:`~coal.study.robustness.sensitivity` (SALib),
  :mod:`~coal.study.robustness.verdicts` (each claim's verdict),
  :mod:`~coal.study.robustness.summary` (the record, JSON and Markdown) and
  :mod:`~coal.study.robustness.plots` (the figures);
* :mod:`~coal.study.robustness.commands`: ``coal sweep`` and ``merge``, the
  workflow's entry points (registered in :mod:`coal.study.cli`).

This module imports none of them, so that a rule depends only on the modules it
runs: the sweep is not rerun when a figure changes.
"""
