"""Nodes of one context spinning in a thread of the test process, stopped in an order rclpy
allows (the shared body of the tests that run nodes in process)."""

from __future__ import annotations

import threading
from typing import Callable, Iterable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

SPIN_SECONDS = 0.05
"""Longest wait of one ``spin_once``: how soon the thread sees that it must stop."""


class SpinThread:
    """The nodes ``make_nodes(context)`` of a fresh context on one SingleThreadedExecutor (as
    the nodes run in production), spun in a daemon thread from construction to :meth:`stop`.

    :meth:`stop` ends the spinning and joins the thread before the executor shuts down and the
    nodes are destroyed: ``Executor.shutdown`` from another thread while ``spin`` runs can fail
    inside ``spin`` (an AttributeError on the executor's guard condition, seen in CI), and a
    callback still running must not meet a destroyed node.
    """

    def __init__(self, make_nodes: Callable[[Context], Iterable[Node]]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = list(make_nodes(self.context))
        for node in self.nodes:
            self.executor.add_node(node)
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stopping.is_set():
            self.executor.spin_once(timeout_sec=SPIN_SECONDS)

    def stop(self) -> None:
        """Stop spinning, then destroy every node (those added later too) and the context."""
        self._stopping.set()
        self._thread.join(timeout=5.0)
        nodes = {id(node): node for node in [*self.nodes, *self.executor.get_nodes()]}
        self.executor.shutdown()
        for node in nodes.values():
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
