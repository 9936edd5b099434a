"""``termes bench latency``: a team build across a delayed, lossy link against a plain one.

For each of ``--rules`` (default paper and dag) and each of two links, plain (the relay with no
delay and no loss) and impaired (``--delay`` one way, ``--loss`` each direction), builds the
structure (default castle) with ``--robots`` slow robots (``--move-seconds`` per move, default
0.02): ``termes central --no-world`` (planner, coordinator) in one network namespace and ``termes
agents --world`` (the agents and the world, whose simulated physics must not cross a network) in
another, joined by a :class:`~termes_ros.cli.netns.DelayedLink`; discovery by static peers
(``--discovery subnet``: multicast, which crosses the link too); each side has a /dev/shm of its
own, as a real host has, so DDS shared memory cannot bypass the link. A UDP echo through each link
first measures its round trip and loss. Prints per run the build seconds (first claim to last
report, the coordinator's clock), the wall seconds (start to summary), the CPU seconds of every
process of the run, the link's packets and losses, and per rules the impaired / plain ratio of the
median build seconds (``--repeat N`` builds on each link, alternating). Exit code 1 if a build is
not complete and clean at the target heights, 2 for bad input or a host that cannot make the link
(it needs root, iproute2 and /dev/net/tun).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import itertools
import json
import os
from pathlib import Path
import resource
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from termes_ros.cli.netns import DelayedLink, EchoResult, missing_support, udp_echo
from termes_ros.cli.options import add_place_arguments
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.schedule import RULES
from termes_ros.planning.structure import load_structure

ECHO_PROBES = 400
"""UDP probes sent through each link before its build."""
SUMMARY_SECONDS = 30.0
"""Longest wait for the central host's summary once every agent has finished."""


@dataclass
class Run:
    """One build across one link."""

    echo: EchoResult
    summary: dict
    cpu_seconds: float
    stats: dict
    error: str = ''

    @property
    def ok(self) -> bool:
        """Complete and clean, at the target heights."""
        return not self.error and bool(self.summary.get('ok'))


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _tail(path: Path) -> str:
    return ' | '.join(path.read_text().strip().splitlines()[-3:]) if path.exists() else ''


def _termes(*argv: str) -> list[str]:
    return [sys.executable, '-m', 'termes_ros.cli.main', *argv]


def build_across(args: argparse.Namespace, rules: str, delay: float, loss: float,
                 out: Path) -> Run:
    """Build once across a new link of ``delay`` and ``loss`` (see the module docstring),
    the logs and the summary in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cpu = _cpu()
    try:
        echo, summary, stats, error = _build(args, rules, delay, loss, out)
    except (RuntimeError, OSError) as e:
        echo, summary, stats, error = EchoResult(0, []), {}, {}, f'the link failed: {e}'
    return Run(echo, summary, _cpu() - cpu, stats, error)


def _build(args: argparse.Namespace, rules: str, delay: float, loss: float, out: Path
           ) -> tuple[EchoResult, dict, dict, str]:
    """The echo, the central host's summary, the relay's counters and what went wrong."""
    summary_file = out / 'summary.json'
    summary_file.unlink(missing_ok=True)
    env = {**os.environ, 'PYTHONUNBUFFERED': '1'}
    subnet = args.discovery == 'subnet'
    discovery = ['--domain-id', str(args.domain_id), '--discovery-range',
                 'SUBNET' if subnet else 'LOCALHOST']
    params = out / 'agents.yaml'
    params.write_text(f'/**/agent:\n  ros__parameters:\n    move_seconds: {args.move_seconds}\n')
    with DelayedLink(delay, loss, args.seed, args.queue) as link:
        echo = udp_echo(link, ECHO_PROBES)
        central = link.start('central', _termes(
            'central', '--no-world', '--structure', args.structure, '--robots',
            str(args.robots), '--rules', rules, '--quiet', '--summary-json', str(summary_file),
            '--log-dir', str(out / 'central-logs'), *discovery), out / 'central.out', env)
        agents = link.start('robots', _termes(
            'agents', '--world', '--count', str(args.robots), '--params-file', str(params),
            '--log-dir', str(out / 'robots-logs'), *discovery,
            *([] if subnet else ['--static-peers', link.address['central']])),
            out / 'robots.out', env)
        error = ''
        try:
            code = agents.wait(timeout=args.timeout)
            if code != 0:
                error = f'agents exited with code {code}: {_tail(out / "robots.out")}'
        except subprocess.TimeoutExpired:
            error = f'agents still running after {args.timeout:.0f} s (logs in {out})'
        deadline = time.monotonic() + SUMMARY_SECONDS
        while not error and not summary_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        if central.poll() is None:
            central.send_signal(signal.SIGINT)
        try:
            central.wait(timeout=30)
        except subprocess.TimeoutExpired:
            error = error or 'termes central did not stop'
        summary = json.loads(summary_file.read_text()) if summary_file.exists() else {}
        if not summary and not error:
            error = f'no summary from termes central: {_tail(out / "central.out")}'
        stats = link.stop_relay()
    return echo, summary, stats, error


def _link_line(run: Run) -> str:
    echo = run.echo
    rtt = f'{statistics.median(echo.rtts) * 1000:.1f}' if echo.rtts else '-'
    legs = []
    for way, label in (('a_to_b', 'central->robots'), ('b_to_a', 'robots->central')):
        c = run.stats.get(way, {})
        share = c.get('lost', 0) / c['received'] if c.get('received') else 0.0
        legs.append(f'{label} {c.get("received", 0)} packets, {c.get("lost", 0)} lost '
                    f'({share:.1%}), {c.get("overflowed", 0)} overflowed')
    return (f'       echo: median RTT {rtt} ms, {echo.loss:.1%} of {echo.sent} probes '
            f'unanswered; link: ' + '; '.join(legs))


def _run(args: argparse.Namespace) -> int:
    load_structure(args.structure)
    if (args.robots < 1 or args.repeat < 1 or args.move_seconds < 0 or args.delay < 0
            or not 0 <= args.loss < 1):
        raise TermesInputError('need --robots >= 1, --repeat >= 1, --move-seconds >= 0, '
                               '--delay >= 0 and 0 <= --loss < 1')
    missing = missing_support()
    if missing:
        raise TermesInputError(f'cannot make the delayed link: {missing}')
    # Started in the background, this process inherits an ignored SIGINT and would pass it on
    # to the nodes, which then could not be stopped; SIGTERM unwinds like Ctrl-C, so the
    # namespaces are removed either way.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    links = {'plain': (0.0, 0.0),
             f'{args.delay * 1000:g}ms/{args.loss:.0%}': (args.delay, args.loss)}
    print(f'{args.structure}, {args.robots} robots, move_seconds {args.move_seconds:g}; central '
          'nodes (planner, coordinator) and agents + world in two network namespaces; '
          f'discovery {args.discovery}')
    print(f'{"rules":>5} {"link":>10} {"build s":>8} {"wall s":>7} {"CPU s":>6} {"steps":>9} '
          f'{"ok":>3}')
    clean = True
    with tempfile.TemporaryDirectory(prefix='termes-bench-latency-') as tmp:
        for rules in args.rules:
            builds: dict[str, list[float]] = {name: [] for name in links}
            for n, name in itertools.product(range(args.repeat), links):
                kind = 'plain' if name == 'plain' else 'impaired'
                run = build_across(args, rules, *links[name],
                                   Path(args.log_dir or tmp) / f'{rules}-{kind}-{n + 1}')
                s = run.summary
                builds[name].append(s.get('build_seconds', 0.0))
                print(f'{rules:>5} {name:>10} {s.get("build_seconds", 0):>8.1f} '
                      f'{s.get("wall_seconds", 0):>7.1f} {run.cpu_seconds:>6.1f} '
                      f'{s.get("steps_done", 0):>4}/{s.get("steps_total", 0):<4} '
                      f'{"yes" if run.ok else "NO":>3}', flush=True)
                print(_link_line(run), flush=True)
                if not run.ok:
                    clean = False
                    print(f'       not clean: {run.error or s.get("error") or s}', flush=True)
            plain, slow = (statistics.median(b) for b in builds.values())
            if plain > 0:
                print(f'{rules:>5} impaired / plain build time: {slow / plain:.2f} (medians '
                      f'{slow:.1f} / {plain:.1f} s of {args.repeat} runs each)', flush=True)
    return 0 if clean else 1


def register(benches: argparse._SubParsersAction) -> None:
    """Add ``termes bench latency``."""
    parser = benches.add_parser('latency', help='a team build across a delayed, lossy link '
                                'against a plain one (needs root)',
                                description=__doc__.splitlines()[0].split(': ', 1)[1])
    parser.add_argument('--structure', default='castle',
                        help='structure file or built-in name (default: castle)')
    parser.add_argument('--robots', type=int, default=3, help='robots (default: 3)')
    parser.add_argument('--rules', nargs='+', choices=RULES, default=list(RULES),
                        help='synchronization rules to measure (default: all)')
    parser.add_argument('--move-seconds', type=float, default=0.02,
                        help="simulated seconds per move of the robots' driver (default: 0.02)")
    parser.add_argument('--delay', type=float, default=0.05,
                        help='one-way delay of the impaired link, s (default: 0.05)')
    parser.add_argument('--loss', type=float, default=0.05,
                        help='loss of the impaired link, each direction (default: 0.05)')
    parser.add_argument('--discovery', choices=('peers', 'subnet'), default='peers',
                        help='peers: LOCALHOST with the central host as static peer; subnet: '
                        'SUBNET multicast (default: peers)')
    parser.add_argument('--repeat', type=int, default=1,
                        help='builds per rules and link, alternating; the ratio is of the '
                        'median build times (default: 1)')
    parser.add_argument('--queue', type=int, default=1024,
                        help='most packets waiting in each direction of a link (default: 1024)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the loss (default: 0)')
    add_place_arguments(parser, 42, 600.0, "the runs' logs and summaries",
                        'a temporary directory, removed afterwards')
    parser.set_defaults(func=_run)
