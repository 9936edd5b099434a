"""The ``world`` node: the simulator's ground truth over ROS (:class:`fleet.world.World`).

The grid comes from the plan on ``/termes/plan`` that the coordinator builds (the plan id on
``/termes/progress``; before the coordinator names one, the first plan that arrives), so the
world and the coordinator always agree on one plan even when two planners publish; before that
every action is refused. Robots have bodies unless the plan runs under the paper rules (the
paper's model: robots pass through each other). A pick-up or drop on the grid names its plan
and step; the world checks them and records which robot moved which step's block (published in
WorldState, the ground truth the coordinator counts). With ``journal`` set the world keeps its
plan and whole state in that SQLite file after every accepted action, and a restarted world
resumes from it.

Service ``/termes/world/action`` (WorldAction) performs one physical action of one robot,
lasting the request's duration, checked by the simulator's physics and the other robots'
bodies, refused with a reason when illegal; ``/termes/world/step`` (ExecuteStep) a whole step
at once. A malformed request is refused, never fatal. Every accepted action goes out on
``/termes/world/motions`` (RobotMotion, RELIABLE, deep history) for observers.
Publishes ``/termes/world/state`` (WorldState: heights, robots, counters) and
``/termes/world/markers`` (visualization_msgs/MarkerArray: blocks and robots, frame ``map``, one
block = ``block_size`` metres), both latched, on change at most ``publish_rate`` and
``marker_rate`` Hz, and ``/diagnostics`` (DiagnosticArray: refused actions, executor lag,
journal) at ``diagnostics_rate`` Hz.
"""

from __future__ import annotations

import time
from typing import Any, NoReturn, Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from termes_msgs.msg import Plan as PlanMsg, PlanProgress, RobotMotion, RobotPose, WorldState
from termes_msgs.srv import ExecuteStep, WorldAction
from visualization_msgs.msg import Marker, MarkerArray

from termes_ros.fleet.driver import perform_step
from termes_ros.fleet.health import journal_health, Lag, lag_health, refusal_health, Tally
from termes_ros.fleet.journal import WorldJournal
from termes_ros.fleet.world import Outcome, World
from termes_ros.nodes import common
from termes_ros.nodes.convert import (cell_msg, cell_of, diagnostics_msg, height_map, motion_msg,
                                      rules_of, seconds_of, step_of, verified_plan_of)
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import Plan, plan_from_dict, plan_to_dict
from termes_ros.planning.schedule import PAPER

ANSWERS_KEPT = 1024
"""Robot ids whose last answer the world keeps for a repeated request."""
STATE_PERIOD = 0.5
"""Seconds between world states when nothing changes (their stamps tell how fresh heights are)."""
_STRUCTURE = ColorRGBA(r=0.55, g=0.55, b=0.6, a=1.0)
_RAMP = ColorRGBA(r=0.95, g=0.6, b=0.15, a=1.0)
_ROBOT = ColorRGBA(r=0.1, g=0.4, b=0.95, a=1.0)
_CARRYING = ColorRGBA(r=0.1, g=0.8, b=0.3, a=1.0)
PLANS_KEPT = 8
"""Plans the world keeps ready to adopt (the coordinator may choose any of them)."""
LAG_WARN_SECONDS = 0.25
LAG_ERROR_SECONDS = 1.0
"""Executor lag (lateness of the publish timer) that is a warning, an error: a world that late
holds up every robot's actions and the coordinator's confirmation of done steps."""


class WorldNode(Node):
    """Serves physical actions and publishes the world."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('world', **kwargs)
        tunables = common.Tunables(self)
        rate = tunables.declare('publish_rate', 20.0,
                                'highest rate of world state and marker messages, Hz',
                                self._set_publish_rate)
        self._size = tunables.declare('block_size', 1.0, 'edge of a block in RViz, metres',
                                      lambda size: self._set_markers('_size', size))
        self._frame = tunables.declare('frame_id', 'map', 'frame of the RViz markers',
                                       lambda frame: self._set_markers('_frame', frame))
        self._marker_period = 1.0 / tunables.declare(
            'marker_rate', 5.0, 'highest rate of RViz marker messages, Hz',
            lambda rate: setattr(self, '_marker_period', 1.0 / rate))
        self._last_markers = 0.0
        self._last_state = 0.0
        self._markers_dirty = False
        self.world: Optional[World] = None
        self._plan_id = ''
        self._target: list[list[int]] = []
        self._dirty = False
        self._plans: dict[str, Plan] = {}
        self._answers: dict[str, tuple[Any, Any]] = {}
        self._plan_rules: dict[str, str] = {}
        self._wanted = ''
        self._journal: Optional[WorldJournal] = None
        journal = common.declare(self, 'journal', '',
                                 'SQLite file the world keeps its state in ("": none)')
        diagnostics_rate = tunables.declare(
            'diagnostics_rate', 1.0, '/diagnostics publishing rate, Hz',
            lambda rate: common.set_rate(self._diagnostics_timer, rate))
        self._journal_path = journal
        self._tally = Tally()
        self._lag = Lag(1.0 / rate, time.monotonic())
        if journal:
            self._journal = WorldJournal(journal)
            self._resume()
        group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(PlanMsg, common.PLAN_TOPIC, self._on_plan,
                                 common.latched(PLANS_KEPT), callback_group=group)
        self.create_subscription(PlanProgress, common.PROGRESS_TOPIC, self._on_progress,
                                 common.reliable(10), callback_group=group)
        self.create_service(ExecuteStep, common.WORLD_STEP_SERVICE, self._on_step,
                            callback_group=group)
        self.create_service(WorldAction, common.WORLD_ACTION_SERVICE, self._on_action,
                            callback_group=group)
        self._state_pub = self.create_publisher(WorldState, common.WORLD_STATE_TOPIC,
                                                common.latched(1))
        self._marker_pub = self.create_publisher(MarkerArray, common.MARKERS_TOPIC,
                                                 common.latched(1))
        self._motion_pub = self.create_publisher(RobotMotion, common.MOTIONS_TOPIC,
                                                 common.latched(common.MOTION_DEPTH))
        self._publish_timer = self.create_timer(1.0 / rate, self._publish, callback_group=group)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, common.DIAGNOSTICS_TOPIC,
                                                      common.reliable(10))
        self._diagnostics_timer = self.create_timer(1.0 / diagnostics_rate,
                                                    self._publish_diagnostics,
                                                    callback_group=group)

    def _set_publish_rate(self, rate: float) -> None:
        """A new highest publishing rate (also the period the executor lag is measured on)."""
        common.set_rate(self._publish_timer, rate)
        self._lag.period = 1.0 / rate

    def _set_markers(self, attribute: str, value: Any) -> None:
        """A new block size or frame: the markers are drawn again with it."""
        setattr(self, attribute, value)
        self._markers_dirty = True

    def _on_plan(self, msg: PlanMsg) -> None:
        if msg.plan_id == self._plan_id or msg.plan_id in self._plans:
            return
        try:
            plan = verified_plan_of(msg)
            self._plan_rules[msg.plan_id] = rules_of(msg)
        except TermesInputError as exc:
            self.get_logger().error(f'plan {msg.plan_id} ignored: {exc}')
            return
        self._plans[msg.plan_id] = plan
        while len(self._plans) > PLANS_KEPT:
            oldest = next(iter(self._plans))
            del self._plans[oldest]
            self._plan_rules.pop(oldest, None)
        if self._wanted and msg.plan_id != self._wanted:
            self.get_logger().warn(f'plan {msg.plan_id} kept aside: the coordinator builds '
                                   f'plan {self._wanted} (two planners?)')
        self._adopt(self._wanted or msg.plan_id)

    def _on_progress(self, msg: PlanProgress) -> None:
        """Follow the coordinator: the plan it builds is the plan the world holds."""
        if msg.plan_id and msg.plan_id != self._wanted:
            self._wanted = msg.plan_id
            self._adopt(msg.plan_id)

    def _adopt(self, pid: str) -> None:
        """Hold plan ``pid`` (if kept and the world is not in use by another plan)."""
        plan = self._plans.get(pid)
        if plan is None or pid == self._plan_id:
            return
        if self.world is not None and (self.world.heights.any() or any(
                b.cell is not None for b in self.world.robots.values())):
            self.get_logger().warn(f'plan {pid} not adopted: the world is in use by plan '
                                   f'{self._plan_id}')
            return
        world = World(len(plan.target), len(plan.target[0]), plan.entries,
                      collisions=self._plan_rules.get(pid) != PAPER, clock=self._seconds)
        self._hold(plan, pid, world)
        if self._journal is not None:
            self._journal.save('plan', plan_to_dict(plan))
            self._journal.save('world', self.world.snapshot())
        bodies = ('robots have bodies' if world.collisions
                  else 'paper rules: robots pass through each other')
        self.get_logger().info(f'world of {len(plan.target)}x{len(plan.target[0])} cells for '
                               f'plan {pid} ({bodies})')

    def _seconds(self) -> float:
        """The world's clock: this node's ROS time, in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_motions(self) -> None:
        """Send the world's new motions to observers, oldest first."""
        for motion in self.world.motions:
            self._motion_pub.publish(motion_msg(motion))
        self.world.motions.clear()

    def _hold(self, plan: Plan, pid: str, world: World) -> None:
        world.adopt_plan(pid, plan.steps)
        self.world, self._plan_id, self._target = world, pid, plan.target
        self._dirty = True

    def _resume(self) -> None:
        """Take up the plan and state the journal keeps (nothing when it keeps none)."""
        data, state = self._journal.load('plan'), self._journal.load('world')
        if data is None or state is None:
            return
        plan = plan_from_dict(data)
        try:
            world = World.from_snapshot(state, plan.steps)
        except TermesInputError as exc:
            raise TermesInputError(f'world journal {self._journal_path}: {exc}') from None
        world.clock = self._seconds
        self._hold(plan, state['plan_id'], world)
        self._plans[self._plan_id] = plan
        self.get_logger().info(f'resumed plan {self._plan_id} from the journal: '
                               f'{len(self.world.done_by)} steps done, '
                               f'{int(self.world.heights.sum())} blocks on the grid')

    def _changed_world(self, done_before: int) -> None:
        """After an action: keep the state, then send its motion, and publish at once if a step
        got done (the coordinator waits for that to count it). The journal comes first: a world
        that stops on a failed write has told nobody of an action its restart will not have."""
        if self._journal is not None:
            self._journal.save('world', self.world.snapshot())
        self._publish_motions()
        self._dirty = True
        if len(self.world.done_by) != done_before:
            self._last_state = 0.0
            self._publish()

    def _answered_before(self, request: Any) -> Optional[Any]:
        """The answer given to this very request (a robot asking again after a lost answer),
        or None: a repeat is answered, never performed twice."""
        seen = self._answers.get(request.robot_id)
        return seen[1] if seen is not None and seen[0] == request else None

    def _remember(self, request: Any, response: Any) -> Any:
        """Keep ``response`` as the answer to ``request`` (the last one per robot id, for at
        most :data:`ANSWERS_KEPT` ids), and return it."""
        self._answers.pop(request.robot_id, None)
        self._answers[request.robot_id] = (request, response)
        while len(self._answers) > ANSWERS_KEPT:
            del self._answers[next(iter(self._answers))]
        return response

    @common.guarded
    def _on_step(self, request: ExecuteStep.Request, response: ExecuteStep.Response):
        """All the actions of one step at once (robots whose actions take no time)."""
        before = self._answered_before(request)
        return before if before is not None else self._remember(
            request, self._perform_step(request, response))

    def _perform_step(self, request: ExecuteStep.Request, response: ExecuteStep.Response):
        response.request_id = request.request_id
        if self.world is None:
            response.accepted, response.reason = False, 'no plan yet: the world has no grid'
            return response
        step = step_of(request.step)
        if request.plan_id and request.plan_id != self._plan_id:
            response.accepted = False
            response.reason = f'step of plan {request.plan_id}, the world holds {self._plan_id}'
            return response
        done_before = len(self.world.done_by)
        out = perform_step(self.world, request.robot_id, step)
        if out.error:
            self._tally.refused('step', out.error)
            self.get_logger().warn(f'refused {request.robot_id} in step {request.step.id}: '
                                   f'{out.error}')
        response.accepted, response.reason = not out.error, out.error or ''
        response.block_moved = out.block_moved
        self._fill_position(response, out.last)
        self._changed_world(done_before)
        return response

    @staticmethod
    def _fill_position(response, out: Outcome) -> None:
        response.on_grid = out.cell is not None
        if out.cell is not None:
            response.position = cell_msg(out.cell)
        response.height, response.carrying_block = out.height, out.carrying
        response.world_actions = out.world_actions

    @common.guarded
    def _on_action(self, request: WorldAction.Request, response: WorldAction.Response):
        """One physical action of one robot."""
        before = self._answered_before(request)
        return before if before is not None else self._remember(
            request, self._perform_action(request, response))

    def _perform_action(self, request: WorldAction.Request, response: WorldAction.Response):
        response.request_id = request.request_id
        world = self.world
        if world is None:
            response.accepted, response.reason = False, 'no plan yet: the world has no grid'
            return response
        cell = cell_of(request.cell)
        step = (None if request.step_id == WorldAction.Request.NO_STEP
                else (request.plan_id, request.step_id))
        seconds = seconds_of(request.duration)
        if not 0 <= seconds < float('inf'):
            response.accepted, response.reason = False, f'negative duration {seconds} s'
            return response
        done_before = len(world.done_by)
        if request.action == WorldAction.Request.ACTION_MOVE:
            out = world.move(request.robot_id, cell, seconds)
        elif request.action == WorldAction.Request.ACTION_LEAVE:
            out = world.leave(request.robot_id, seconds)
        elif request.action == WorldAction.Request.ACTION_PICK_UP:
            out = world.pick_up(request.robot_id, cell, request.reservoir, step, seconds)
        elif request.action == WorldAction.Request.ACTION_DROP:
            out = world.drop(request.robot_id, cell, request.reservoir, step, seconds)
        elif request.action == WorldAction.Request.ACTION_RETIRE:
            out = world.retire(request.robot_id)
        else:
            response.accepted, response.reason = False, f'unknown action {request.action}'
            return response
        if not out.accepted:
            self._tally.refused('action', out.reason)
            self.get_logger().warn(f'refused {request.robot_id}: {out.reason}')
        response.accepted, response.reason = out.accepted, out.reason
        self._fill_position(response, out)
        self._changed_world(done_before)
        return response

    def _publish_diagnostics(self) -> None:
        """Refused actions, executor lag and the journal on /diagnostics (the levels:
        :mod:`termes_ros.fleet.health`)."""
        w = self.world
        detail = (f'plan {self._plan_id}, {len(w.done_by)} steps done' if w is not None
                  else 'no plan')
        healths = [refusal_health('world', self._tally),
                   lag_health('world', self._lag, LAG_WARN_SECONDS, LAG_ERROR_SECONDS),
                   journal_health('world', self._journal_path, self._plan_id, detail)]
        self._diagnostics_pub.publish(diagnostics_msg(healths, self.get_fully_qualified_name(),
                                                      self.get_clock().now().to_msg()))

    def _publish(self) -> None:
        self._lag.tick(time.monotonic())
        if self.world is None:
            return
        if self._markers_dirty and time.monotonic() - self._last_markers >= self._marker_period:
            self._markers_dirty = False
            self._last_markers = time.monotonic()
            self._marker_pub.publish(self._markers(self.get_clock().now().to_msg()))
        if not self._dirty and time.monotonic() - self._last_state < STATE_PERIOD:
            return
        self._markers_dirty = self._markers_dirty or self._dirty
        self._dirty = False
        self._last_state = time.monotonic()
        stamp = self.get_clock().now().to_msg()
        w = self.world
        msg = WorldState(plan_id=self._plan_id, heights=height_map(w.heights.tolist(), stamp),
                         robots=[self._pose(rid, b) for rid, b in sorted(w.robots.items())],
                         actions_accepted=w.accepted, actions_refused=w.refused,
                         last_refusal=w.last_refusal, collisions_modelled=w.collisions,
                         collisions_refused=w.collisions_refused, blocks_dropped=w.dropped,
                         blocks_picked_up=w.picked_up,
                         blocks_taken_from_reservoir=w.taken_from_reservoir,
                         blocks_returned_to_reservoir=w.returned_to_reservoir,
                         blocks_held_by_retired=w.held_by_retired,
                         done_steps=list(w.done_by), done_by=list(w.done_by.values()))
        msg.header.stamp = stamp
        self._state_pub.publish(msg)

    @staticmethod
    def _pose(robot_id: str, body) -> RobotPose:
        pose = RobotPose(robot_id=robot_id, on_grid=body.cell is not None,
                         carrying_block=body.carrying)
        if body.cell is not None:
            pose.cell = cell_msg(body.cell)
        return pose

    def _point(self, r: int, c: int, level: float) -> Point:
        """Centre of a block at (r, c), ``level`` blocks up; x to the east, y to the north."""
        s = self._size
        return Point(x=c * s, y=-r * s, z=(level + 0.5) * s)

    def _markers(self, stamp) -> MarkerArray:
        """One CUBE_LIST for all blocks (ramp blocks above the target in orange), one marker
        per robot (a cube on its cell, green when carrying; at the reservoir off the grid)."""
        w = self.world
        blocks = Marker(ns='blocks', id=0, type=Marker.CUBE_LIST, action=Marker.ADD)
        blocks.header.frame_id, blocks.header.stamp = self._frame, stamp
        blocks.scale.x = blocks.scale.y = blocks.scale.z = self._size * 0.95
        blocks.pose.orientation.w = 1.0
        for (r, c), h in ((rc, int(v)) for rc, v in _cells(w.heights)):
            for level in range(h):
                blocks.points.append(self._point(r, c, level))
                blocks.colors.append(_STRUCTURE if level < self._target[r][c] else _RAMP)
        out = MarkerArray(markers=[blocks])
        for i, (rid, body) in enumerate(sorted(w.robots.items())):
            m = Marker(ns='robots', id=i, type=Marker.CUBE, action=Marker.ADD, text=rid)
            m.header.frame_id, m.header.stamp = self._frame, stamp
            m.scale.x = m.scale.y = m.scale.z = self._size * 0.6
            m.color = _CARRYING if body.carrying else _ROBOT
            m.pose.orientation.w = 1.0
            if body.cell is None:
                m.pose.position = self._point(-2, -2 - i, -1)
            else:
                r, c = body.cell
                m.pose.position = self._point(r, c, int(w.heights[r, c]))
            out.markers.append(m)
        return out


def _cells(heights):
    """((row, col), height) of every non-empty cell."""
    rows, cols = heights.shape
    return (((r, c), heights[r, c]) for r in range(rows) for c in range(cols) if heights[r, c])


def main(args: Optional[list[str]] = None) -> NoReturn:
    """Console entry point ``world``."""
    common.run(WorldNode, args)


if __name__ == '__main__':
    main()
