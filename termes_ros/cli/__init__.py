"""The ``termes`` command line: one module per verb, each with ``register(subparsers)``; the
modules they share: ``options`` (flags), ``progress`` (status line), ``team_run`` and
``processes`` (team runs on ROS 2), ``table1_setup`` (the Table 1 benchmarks)."""

import os as _os
import sys as _sys

from termes_ros.nodes import signals as _signals

if _sys.argv and (_sys.argv[0] == '-m' or _os.path.basename(_sys.argv[0]) == 'termes'):
    _signals.exit_on_signals()  # the ``termes`` command starting: a stop signal ends it, code 0
