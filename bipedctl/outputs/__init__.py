"""What a run leaves: metrics (pure functions of a trajectory), report, figures, run folders.

* :mod:`~bipedctl.outputs.metrics`: the summary of a run (``metrics.json``);
* :mod:`~bipedctl.outputs.report`: ``report.md``;
* :mod:`~bipedctl.outputs.plots`: ``figures/*.png``;
* :mod:`~bipedctl.outputs.artifacts`: a run folder written whole;
* :mod:`~bipedctl.outputs.run_folder`: folders claimed before a run, written atomically;
* :mod:`~bipedctl.provenance`: the software versions a run folder records.
"""
