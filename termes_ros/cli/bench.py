"""``termes bench NAME``: benchmarks that print figures; one module ``bench_<name>`` each."""

from __future__ import annotations

import argparse
import importlib

BENCHES = ('trees', 'search', 'table1', 'table2', 'team', 'faults', 'execution', 'live', 'site',
           'peers', 'scale', 'latency')


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` and every benchmark below it."""
    parser = subparsers.add_parser('bench', help='run a benchmark and print its figures')
    benches = parser.add_subparsers(dest='bench', metavar='NAME',
                                    parser_class=type(parser))
    benches.required = True
    for name in BENCHES:
        importlib.import_module(f'termes_ros.cli.bench_{name}').register(benches)
