"""The application tier: the jobs behind ``auv-symbolic demo``, ``analyse`` and ``sweep``.

Each module imports the library's modules directly (never the package face
``auv_symbolic``), so the spine of the pipeline can be read off its imports:

* :mod:`.case`: :class:`~.case.CaseConfig` (a design case and how it is
  checked) and :func:`~.case.build_case`, the one place that turns a case into
  vehicle, model, trim point, linearisation, subsystem, waves and law;
* :mod:`.demo`: :func:`~.demo.run_demo`, one case checked end to end
  (:class:`~.demo.DemoResult`);
* :mod:`.sweep`: :func:`~.sweep.run_sweep`, one case per (speed, tau) cell on
  any executor (:class:`~.sweep.SweepResult`);
* :mod:`.analyse`: :func:`~.analyse.run_analyse`, the exact analysis of a case's loop
  (margins, delay interval, stability chart, sea-state statistics against ensembles;
  :class:`~.analyse.AnalyseResult`), and :func:`~.analyse.analyse_loop`, the part the demo
  reports; :mod:`.analyse_report` writes its figures, ``margins.json`` and ``report.md``;
* :mod:`.figures`: the figures the demo and the sweep write;
* :mod:`.report`: ``results.json``, ``matrices.npz``, ``report.md`` and the
  sweep's files;
* :mod:`.arguments`: the argparse types the command modules (``cli``) and the
  benchmarks (``bench``) share.

This ``__init__`` imports nothing, so ``auv_symbolic.app.arguments`` stays
cheap for the command line's ``--help``.
"""
