"""One side of the DDS smoke test, run as its own OS process.

``talk TOPIC JSON`` publishes the ``termes_msgs/StepBatch`` described by JSON ten times a second
until terminated; ``listen TOPIC SECONDS`` prints the first batch it receives as one JSON line
and exits 0, or exits 1 if none arrives in time. The JSON form is the one of
:func:`batch_from_dict` / :func:`batch_to_dict`.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from termes_msgs.msg import Cell, Step, StepBatch


def batch_from_dict(data: dict[str, Any]) -> StepBatch:
    """A StepBatch from ``{'plan_id', 'index', 'count', 'steps': [{'id', 'wave', 'op', ...}]}``."""
    steps = [Step(id=s['id'], wave=s['wave'], op=s['op'],
                  cell=Cell(row=s['cell'][0], col=s['cell'][1]),
                  path=[Cell(row=r, col=c) for r, c in s['path']])
             for s in data['steps']]
    return StepBatch(plan_id=data['plan_id'], index=data['index'], count=data['count'],
                     steps=steps)


def batch_to_dict(msg: StepBatch) -> dict[str, Any]:
    """Inverse of :func:`batch_from_dict` (the header is not carried)."""
    return {
        'plan_id': msg.plan_id, 'index': msg.index, 'count': msg.count,
        'steps': [{'id': s.id, 'wave': s.wave, 'op': s.op, 'cell': [s.cell.row, s.cell.col],
                   'path': [[c.row, c.col] for c in s.path]} for s in msg.steps],
    }


def talk(node: Node, topic: str, payload: str) -> int:
    """Publish the batch periodically until SIGTERM/SIGINT (rclpy's handlers end the spin)."""
    msg = batch_from_dict(json.loads(payload))
    publisher = node.create_publisher(StepBatch, topic, 10)

    def publish() -> None:
        msg.header.stamp = node.get_clock().now().to_msg()
        publisher.publish(msg)

    node.create_timer(0.1, publish)
    try:
        rclpy.spin(node)
    except ExternalShutdownException:
        pass
    return 0


def listen(node: Node, topic: str, seconds: str) -> int:
    """Print the first batch received on ``topic`` as JSON; 1 if none within ``seconds``."""
    received: list[StepBatch] = []
    node.create_subscription(StepBatch, topic, received.append, 10)
    deadline = node.get_clock().now().nanoseconds + int(float(seconds) * 1e9)
    while not received and node.get_clock().now().nanoseconds < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not received:
        print(f'no StepBatch on {topic} within {seconds} s', file=sys.stderr)
        return 1
    print(json.dumps(batch_to_dict(received[0])), flush=True)
    return 0


def main(argv: list[str]) -> int:
    """Run the role named by ``argv[0]`` with its two arguments."""
    role, topic, arg = argv
    rclpy.init()
    node = Node(f'termes_smoke_{role}')
    try:
        return {'talk': talk, 'listen': listen}[role](node, topic, arg)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
