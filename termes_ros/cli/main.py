"""Entry point of the ``termes`` command.

Each verb lives in its own module ``termes_ros.cli.<verb>`` exposing ``register(subparsers)``,
which adds an argparse sub-parser whose ``func(args) -> int`` does the work. Bad input anywhere
below raises :class:`TermesInputError`; it is printed here as one line and the exit code is 2.
SIGINT and SIGTERM stop any verb with exit code 0, as they stop a node: until the arguments are
parsed (the verbs' modules imported) at once (``termes_ros.cli``: an exception raised inside an
extension's import comes out as an ImportError traceback), then as KeyboardInterrupt
(``termes: interrupted``), which the verb's clean-up sees (``termes team`` stops its nodes).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from termes_ros import __version__
from termes_ros.nodes import signals
from termes_ros.planning.errors import TermesInputError

VERBS = ('plan', 'check', 'schedule', 'render', 'team', 'central', 'agents', 'bench')


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are a single line and exit code 2."""

    def error(self, message: str) -> None:
        """Print the usage error as one line and exit 2 (argparse calls this)."""
        self.exit(2, f'{self.prog}: error: {message} (see --help)\n')


def build_parser() -> argparse.ArgumentParser:
    """The full ``termes`` parser with every verb registered."""
    parser = OneLineParser(prog='termes', description=__doc__.splitlines()[0])
    parser.add_argument('--version', action='version', version=f'termes {__version__}')
    subparsers = parser.add_subparsers(dest='verb', metavar='VERB', parser_class=OneLineParser)
    subparsers.required = True
    for verb in VERBS:
        importlib.import_module(f'termes_ros.cli.{verb}').register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``termes``; returns the process exit code."""
    previous = {number: signal.getsignal(number) for number in signals.STOP_SIGNALS}
    signals.exit_on_signals()
    try:
        args = build_parser().parse_args(argv)
        signals.interrupt_on_signals()
        return int(args.func(args) or 0)
    except TermesInputError as exc:
        print(f'termes: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('termes: interrupted', file=sys.stderr)
        return 0
    finally:  # for a caller in the same process (tests)
        for number, handler in previous.items():
            signal.signal(number, handler)


if __name__ == '__main__':
    sys.exit(main())
