"""A rogue participant for ``termes bench faults``: one burst of hostile traffic, then exit 0.

Run as ``python -m termes_ros.cli.rogue ROBOT_ID ...`` in the team's domain. Within a few
seconds it sends, as any local process without credentials could:

- fake reports: every step of ``--steps`` reported done for each robot id, under a forged
  session, with request ids at the top of their range, once with a step claimed next;
- a flood within the bounds: ``--flood`` forged heartbeats and claims for each robot id;
- admin actions without the admin token: resets with an empty and with a wrong token;
- malformed requests: a 1 MB robot id, world actions and steps with unknown operations, cells
  far off the grid, unknown robots and plans;
- malformed messages: a plan and a world state whose height maps claim 2^32 - 1 rows and no
  columns, and an action count for a revision that does not exist.

It answers nothing and waits for no answer longer than ``--seconds``; what each node does with
the traffic is for the bench to judge (the build must finish as if the rogue were not there).
Its one output line counts the requests answered and the requests accepted.
"""

from __future__ import annotations

import argparse
import sys
import time

ROW_BOMB = 2 ** 32 - 1
TOP_REQUEST_ID = 2 ** 64 - 1


def _requests(robots: list[str], steps: int, flood: int):
    """``(service kind, request fields)`` of the burst, in sending order."""
    forged = 'f' * 16
    for rid in robots:
        for step in range(steps):
            yield 'report', dict(robot_id=rid, session=forged, request_id=TOP_REQUEST_ID - step,
                                 plan_id='', step_id=step, outcome=0, claim_next=step == 0,
                                 claim_request_id=TOP_REQUEST_ID)
        for i in range(flood):
            yield 'heartbeat', dict(robot_id=rid, session=forged)
            yield 'claim', dict(robot_id=rid, session=forged, request_id=i + 1)
    yield 'reset', dict(plan_id='', admin_token='')
    yield 'reset', dict(plan_id='', admin_token='not the token')
    yield 'register', dict(robot_id='r' * 2 ** 20, plan_id='', resuming=False, speed_factor=1.0)
    yield 'register', dict(robot_id='rogue', plan_id='', resuming=True, speed_factor=float('nan'))
    for rid in robots + ['ghost']:
        yield 'action', dict(robot_id=rid, request_id=TOP_REQUEST_ID, action=9, plan_id='x',
                             step_id=0, reservoir=False)
        yield 'action', dict(robot_id=rid, request_id=1, action=0, plan_id='', step_id=7,
                             cell=dict(row=2 ** 31 - 1, col=-2 ** 31))
        yield 'step', dict(robot_id=rid, request_id=1, plan_id='x',
                           step=dict(id=0, op=7, cell=dict(row=-1, col=10 ** 6)))


def _fill(message, fields: dict) -> None:
    """Set ``fields`` on ``message``, nested dicts on nested messages."""
    for name, value in fields.items():
        if isinstance(value, dict):
            _fill(getattr(message, name), value)
        else:
            setattr(message, name, value)


def run(robots: list[str], steps: int, flood: int, seconds: float) -> tuple[int, int, int]:
    """Send the burst; (requests sent, answered, accepted)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from termes_msgs.msg import ActionCount, Plan as PlanMsg, WorldState
    from termes_msgs.srv import (ClaimStep, ExecuteStep, Heartbeat, RegisterRobot, ReportStep,
                                 ResetBuild, WorldAction)

    from termes_ros.nodes import common

    services = {'report': (ReportStep, common.REPORT_SERVICE),
                'heartbeat': (Heartbeat, common.HEARTBEAT_SERVICE),
                'claim': (ClaimStep, common.CLAIM_SERVICE),
                'reset': (ResetBuild, common.RESET_SERVICE),
                'register': (RegisterRobot, common.REGISTER_SERVICE),
                'action': (WorldAction, common.WORLD_ACTION_SERVICE),
                'step': (ExecuteStep, common.WORLD_STEP_SERVICE)}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('rogue', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        clients = {kind: node.create_client(srv, name) for kind, (srv, name) in services.items()}
        bombs = [(PlanMsg, common.PLAN_TOPIC), (WorldState, common.WORLD_STATE_TOPIC)]
        for kind, topic in bombs:
            message = kind()
            field = message.structure if kind is PlanMsg else message.heights
            field.rows, field.cols = ROW_BOMB, 0
            node.create_publisher(kind, topic, common.latched(1)).publish(message)
        count = ActionCount(robot_id=robots[0] if robots else 'ghost', epoch='forged',
                            number=2 ** 31 - 1, done=2 ** 32 - 1, world_actions=2 ** 32 - 1)
        node.create_publisher(ActionCount, common.ACTION_COUNTS_TOPIC,
                              common.latched(1)).publish(count)
        deadline = time.monotonic() + seconds
        futures = []
        for kind, fields in _requests(robots, steps, flood):
            srv = services[kind][0]
            request = srv.Request()
            _fill(request, fields)
            futures.append(clients[kind].call_async(request))
            executor.spin_once(timeout_sec=0.0)
        while time.monotonic() < deadline and not all(f.done() for f in futures):
            executor.spin_once(timeout_sec=0.05)
        answered = [f.result() for f in futures if f.done() and f.result() is not None]
        accepted = sum(bool(getattr(a, 'accepted', False)) for a in answered)
        return len(futures), len(answered), accepted
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='rogue', description=__doc__.splitlines()[0])
    parser.add_argument('robots', nargs='*', help='robot ids to impersonate')
    parser.add_argument('--steps', type=int, default=40, help='steps to report done (40)')
    parser.add_argument('--flood', type=int, default=50,
                        help='forged heartbeats and claims per robot (50)')
    parser.add_argument('--seconds', type=float, default=5.0,
                        help='longest wait for answers, s (5)')
    args = parser.parse_args(argv)
    sent, answered, accepted = run(args.robots, args.steps, args.flood, args.seconds)
    print(f'rogue: {sent} requests sent, {answered} answered, {accepted} accepted', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
