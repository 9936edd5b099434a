"""What every termes node shares: topic and service names, QoS profiles, parameters, main().

Names are absolute so that agents in their own namespaces (``/robot1``, ...) reach the shared
topics and services; an agent's own topics (``state``) are relative to its namespace.
"""

from __future__ import annotations

import faulthandler
import functools
import inspect
import math
import os
import sys
from typing import Any, Callable, NoReturn, Optional

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)

from termes_ros.fleet import parameters
from termes_ros.fleet.journal import JournalError
from termes_ros.nodes import signals
from termes_ros.planning.errors import TermesInputError

PLAN_TOPIC = '/termes/plan'
BATCHES_TOPIC = '/termes/batches'
PROGRESS_TOPIC = '/termes/progress'
WORLD_STATE_TOPIC = '/termes/world/state'
MOTIONS_TOPIC = '/termes/world/motions'
SCHEDULE_TOPIC = '/termes/schedule'
ACTION_COUNTS_TOPIC = '/termes/action_counts'
MARKERS_TOPIC = '/termes/world/markers'
DIAGNOSTICS_TOPIC = '/diagnostics'
ROBOT_STATE_TOPIC = 'state'
REGISTER_SERVICE = '/termes/coordinator/register'
HEARTBEAT_SERVICE = '/termes/coordinator/heartbeat'
CLAIM_SERVICE = '/termes/coordinator/claim'
REPORT_SERVICE = '/termes/coordinator/report'
RESET_SERVICE = '/termes/coordinator/reset'
WORLD_ACTION_SERVICE = '/termes/world/action'
WORLD_STEP_SERVICE = '/termes/world/step'
BUILD_ACTION = '/termes/build'

_BAD_REQUEST = (TermesInputError, ValueError, TypeError, KeyError, IndexError, OverflowError,
                AttributeError)
"""What a malformed request can make a handler raise."""

SHUTDOWN_RACE = (rclpy_implementation.RCLError, InvalidHandle)
"""What rclpy raises in a thread (an agent's worker) whose node or context the main thread's
clean-up destroyed under it: an orderly end once the node is stopping."""

SPIN_TIMEOUT_SECONDS = 0.1
"""Longest wait of one ``spin_once`` of a node, so a stop signal is seen that soon."""
CLEANUP_SECONDS = 10.0
"""Longest clean-up of a stopping node (an agent's alone waits up to 2 s for its worker)."""

ROBOT_STATE_DEPTH = 10000
"""History kept per robot state topic, so an observer that starts late or lags misses nothing
(a robot publishes about two states per step, and one robot may run thousands of steps)."""
MOTION_DEPTH = 10000
"""History kept on the world's motion topic, for an observer that lags."""
COUNTS_DEPTH = 1000
"""Queue of a reader of the action counts: every robot's counts share one topic, so a short
queue could drop one robot's last count under another's newer ones (a writer keeps only its
last, for late readers)."""


def latched(depth: int = 1) -> QoSProfile:
    """RELIABLE + TRANSIENT_LOCAL: late joiners get the last ``depth`` messages."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1, depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def heartbeats() -> QoSProfile:
    """BEST_EFFORT + VOLATILE, for the heartbeat service: a reliable stream delivers in order,
    so one lost heartbeat would hold back the next ones until it is repaired (seconds over a
    lossy link, longer than a lease); a lost best-effort heartbeat is just replaced by the next,
    a second later. Its clients must use it too."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def reliable(depth: int = 10) -> QoSProfile:
    """RELIABLE + VOLATILE, for streams where only new messages matter."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


INT64_MAX = 2 ** 63 - 1


def descriptor(node_name: str, name: str, default: Any, description: str,
               read_only: bool) -> ParameterDescriptor:
    """The descriptor of a parameter: its description, whether it is read-only, and its legal
    range from :data:`termes_ros.fleet.parameters.RANGES` (FloatingPointRange or IntegerRange;
    a bound that excludes its end is named in ``additional_constraints``). Typing stays
    dynamic so that a mistyped value reaches :func:`~termes_ros.fleet.parameters.check`."""
    out = ParameterDescriptor(description=description, read_only=read_only,
                              dynamic_typing=True)
    limits = parameters.RANGES.get(node_name, {}).get(name)
    if limits is None or type(default) not in (int, float):
        return out
    low, low_ok, high = limits
    if type(default) is float:
        out.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                       to_value=float(high), step=0.0)]
    else:
        out.integer_range = [IntegerRange(from_value=int(low), step=0,
                                          to_value=INT64_MAX if math.isinf(high) else int(high))]
    if not low_ok:
        out.additional_constraints = f'> {low:g}'
    return out


def declare(node: Node, name: str, default: Any, description: str,
            read_only: bool = True) -> Any:
    """Declare a parameter with its :func:`descriptor` and return its value, checked
    (:func:`termes_ros.fleet.parameters.check`: TermesInputError, one line, for a value of the
    wrong type, out of range, NaN or infinite). The value is checked before the range is
    attached, so a bad start-up value gets that one-line error, not rclpy's exception."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                              dynamic_typing=True))
    value = parameters.check(node.get_name(), name, node.get_parameter(name).value, default)
    node.set_descriptor(name, descriptor(node.get_name(), name, default, description,
                                         read_only))
    return value


class Tunables:
    """The parameters of one node that may change at run time (``ros2 param set``).

    A new value is checked by :func:`~termes_ros.fleet.parameters.check` before it is taken
    (refused with that reason otherwise, the parameter keeping its value), then handed, checked
    and converted, to the parameter's ``apply``. Every other parameter stays read-only.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._tunables: dict[str, tuple[Any, Callable[[Any], None]]] = {}
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._apply)

    def declare(self, name: str, default: Any, description: str,
                apply: Callable[[Any], None]) -> Any:
        """:func:`declare` a parameter that may change at run time; ``apply(value)`` puts a
        new value into effect. Returns the start-up value."""
        value = declare(self._node, name, default, description, read_only=False)
        self._tunables[name] = (default, apply)
        return value

    def _check(self, changed: list) -> SetParametersResult:
        for parameter in changed:
            tunable = self._tunables.get(parameter.name)
            if tunable is None:
                continue
            try:
                parameters.check(self._node.get_name(), parameter.name, parameter.value,
                                 tunable[0])
            except TermesInputError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, changed: list) -> None:
        for parameter in changed:
            tunable = self._tunables.get(parameter.name)
            if tunable is not None:
                tunable[1](parameters.check(self._node.get_name(), parameter.name,
                                            parameter.value, tunable[0]))
                self._node.get_logger().info(f'parameter {parameter.name} is now '
                                             f'{parameter.value!r}')


def set_rate(timer: Any, rate: float) -> None:
    """Make ``timer`` fire ``rate`` times a second from now on."""
    timer.timer_period_ns = round(1e9 / rate)


def guarded(handler: Callable) -> Callable:
    """Wrap a service callback ``handler(self, request, response)`` (plain or coroutine) so that
    a request it cannot handle is answered ``accepted = False`` with the reason and logged,
    never kills the node. A JournalError still stops the node (its record cannot be trusted)."""
    def refuse(node: Node, response: Any, exc: Exception) -> Any:
        node.get_logger().warn(f'{handler.__name__}: request refused: {exc}')
        response.accepted, response.reason = False, f'bad request: {exc}'
        return response

    if inspect.iscoroutinefunction(handler):
        @functools.wraps(handler)
        async def guard_coroutine(node: Node, request: Any, response: Any) -> Any:
            try:
                return await handler(node, request, response)
            except JournalError:
                raise
            except _BAD_REQUEST as exc:
                return refuse(node, response, exc)
        return guard_coroutine

    @functools.wraps(handler)
    def guard(node: Node, request: Any, response: Any) -> Any:
        try:
            return handler(node, request, response)
        except JournalError:
            raise
        except _BAD_REQUEST as exc:
            return refuse(node, response, exc)
    return guard


class NodeExit(Exception):
    """Raised by a node's callback to end its process with exit ``code`` and one line
    (``termes: error: <message>``): a state the node cannot go on from, but a fresh process
    can."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def run(make_node: Callable[[], Node], args: Optional[list[str]] = None) -> NoReturn:
    """Create the node and spin it on a SingleThreadedExecutor until a stop signal (the Jazzy
    idiom, one ``spin_once`` at a time), clean up, and end the process with its exit code.
    Every node is written for one thread: Jazzy's MultiThreadedExecutor also busy-loops while
    a task waits for a free worker (ros2/rclpy#1547).

    SIGINT and SIGTERM stop the node with exit code 0 (:mod:`termes_ros.nodes.signals`),
    whenever they come. rclpy installs no signal handlers (nothing shuts the context down under
    the executor); while the node is built a signal raises KeyboardInterrupt, and once it spins
    a signal is only recorded and the loop ends before the next ``spin_once`` (at most
    :data:`SPIN_TIMEOUT_SECONDS` later), so it never lands inside rclpy. Bad input
    (TermesInputError while building the node) is logged as one line, exit code 2; a
    :class:`NodeExit` out of a callback, as one line with its exit code.

    The clean-up (the node, the context, and with it the DDS participant) is bounded by
    :data:`CLEANUP_SECONDS`: past that, every thread's stack goes to stderr and the process
    ends with code 1. Then the process ends at once (``os._exit``): nothing of the node is left,
    and the interpreter's own teardown would run the middleware's static destructors, which
    Fast DDS has been reported to hang in at exit (eProsima/Fast-DDS#1921). A fatal signal
    (a segmentation fault inside a library) writes every thread's stack to stderr first.
    """
    faulthandler.enable(all_threads=True)  # a fatal signal (SIGSEGV in a library) writes stacks
    code = _spin(make_node, args)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _spin(make_node: Callable[[], Node], args: Optional[list[str]]) -> int:
    """:func:`run` up to the end of the process: its exit code."""
    signals.interrupt_on_signals()
    node = None
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except rclpy_implementation.RCLError as exc:  # malformed --ros-args
            raise TermesInputError(f'bad ROS arguments: {exc}') from None
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        signals.record_signals()
        while not signals.received():  # also a signal whose KeyboardInterrupt was caught
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_SECONDS)
    except TermesInputError as exc:
        print(f'termes: error: {exc}', file=sys.stderr)
        return 2
    except NodeExit as exc:
        print(f'termes: error: {exc}', file=sys.stderr)
        return exc.code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signals.ignore_signals()
        faulthandler.dump_traceback_later(CLEANUP_SECONDS, exit=True)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        rclpy.get_default_context().destroy()
        faulthandler.cancel_dump_traceback_later()
    return 0
