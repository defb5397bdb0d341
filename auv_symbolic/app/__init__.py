"""The application tier: what the command line and the benchmarks are built on.

* :mod:`.arguments`: the argparse types the command modules (``cli``) and the
  benchmarks (``bench``) share.

This ``__init__`` imports nothing, so ``auv_symbolic.app.arguments`` stays
cheap for the command line's ``--help``.
"""
