"""``python -m auv_symbolic``: the ``auv-symbolic`` command (same sub-commands, options and exit codes)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
