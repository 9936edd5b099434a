"""The ``planner`` node: plans a structure, publishes the plan (latched), serves the Build action.

Parameters (read-only): ``structure`` (file path or built-in name), ``tree``, ``search_flips``,
``seed``, ``pad`` (-1: the planner's default), ``short_trips`` (robots take the shortest way over
the cells no step builds on; false: the planning tree as it is), ``robots`` and ``rules`` (what
the batches are cut for and what the coordinator is to enforce), ``plan_at_start`` (plan and
publish that structure at start-up, as ``ros2 run termes_ros planner`` always did; false: only
Build goals make plans). Topic: ``/termes/plan`` (termes_msgs/Plan, RELIABLE +
TRANSIENT_LOCAL, depth 1, so late joiners get it); its ``stats.batches`` is the offline
schedule's batch count. The batches robots follow are the coordinator's (it re-cuts them for the
live fleet), so the coordinator, not the planner, publishes ``/termes/batches``.

Action ``/termes/build`` (termes_msgs/action/Build): a goal names a structure, robots, rules and
tree (the other planning parameters as above); the planner plans it, publishes that plan
(replacing the one before), sends the coordinator's progress on it as feedback and ends with
the build: succeeded when finished, aborted when the goal is bad or the coordinator refuses the
plan (another build is unfinished), canceled on request (the build itself goes on: the
coordinator, not the planner, runs it). The simulated world holds one build: it adopts a new plan
only while its grid is empty, so a second build needs a fresh world.
"""

from __future__ import annotations

from typing import Any, NoReturn, Optional

from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from termes_msgs.action import Build
from termes_msgs.msg import Plan as PlanMsg, PlanProgress

from termes_ros.fleet import parameters
from termes_ros.nodes import common
from termes_ros.nodes.convert import decode, plan_msg, RULES_CODES, seconds_of
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.plan import plan_id
from termes_ros.planning.planner import make_plan, PlannerOptions, tree_for_team
from termes_ros.planning.schedule import paper_batches, RULES
from termes_ros.planning.structure import load_structure


class PlannerNode(Node):
    """Plans in the constructor (TermesInputError on bad parameters), publishes, then serves
    Build goals."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('planner', **kwargs)
        structure = common.declare(self, 'structure', 'castle',
                                   'structure file (.txt .csv .json .yaml .npy) or built-in name')
        defaults = PlannerOptions()
        self._tree = common.declare(self, 'tree', '', 'spanning tree: mst, rbr, rmst, bfs, '
                                    'random, or the rays forest ("": rays for more than one '
                                    'robot, else mst)')
        self._flips = common.declare(self, 'search_flips', defaults.search_flips,
                                     'local-search flips on the tree (0: none)')
        self._seed = common.declare(self, 'seed', defaults.seed, 'seed of every random choice')
        self._pad = common.declare(self, 'pad', -1, 'rings of empty cells around the structure '
                                                    '(-1: planner default)')
        self._short_trips = common.declare(self, 'short_trips', defaults.short_trips,
                                           'shortest ways over the cells no step builds on')
        robots = common.declare(self, 'robots', 3, 'robot count the batches are cut for')
        rules = common.declare(self, 'rules', 'dag', 'synchronization rules: paper or dag')
        at_start = common.declare(self, 'plan_at_start', True,
                                  'plan the structure above at start-up (false: only Build goals)')
        if rules not in RULES:
            raise TermesInputError(f'rules must be paper or dag, got {rules!r}')
        self._plan_pub = self.create_publisher(PlanMsg, common.PLAN_TOPIC, common.latched(1))
        if at_start:
            self._publish_plan(structure, robots, rules, self._tree)
        group = ReentrantCallbackGroup()
        self._progress_waiters: list[Future] = []
        self.create_subscription(PlanProgress, common.PROGRESS_TOPIC, self._on_progress,
                                 common.reliable(10), callback_group=group)
        self._build_server = ActionServer(self, Build, common.BUILD_ACTION, self._execute,
                                          cancel_callback=lambda handle: CancelResponse.ACCEPT,
                                          callback_group=group)

    def _publish_plan(self, structure: str, robots: int, rules: str, tree: str) -> str:
        """Plan ``structure`` and publish it (latched); its plan id. TermesInputError for a
        structure or tree the planner refuses. No tree: :func:`tree_for_team`."""
        tree = tree_for_team(tree, robots)
        plan = make_plan(load_structure(structure), tree=tree,
                         pad=None if self._pad < 0 else self._pad, seed=self._seed,
                         search_flips=self._flips, short_trips=self._short_trips)
        pid = plan_id(plan)
        batches = paper_batches(plan, robots)
        self._plan_pub.publish(plan_msg(plan, pid, structure, robots, rules, len(batches),
                                        self.get_clock().now().to_msg()))
        self.get_logger().info(f'plan {pid}: {len(plan.steps)} steps, {len(batches)} batches '
                               f'for {robots} robots ({rules} rules), structure {structure}, '
                               f'tree {tree}')
        return pid

    # -- the Build action ---------------------------------------------------------------

    def _on_progress(self, msg: PlanProgress) -> None:
        waiters, self._progress_waiters = self._progress_waiters, []
        for waiter in waiters:
            if not waiter.done():
                waiter.set_result(msg)

    async def _next_progress(self) -> PlanProgress:
        waiter = Future()
        self._progress_waiters.append(waiter)
        return await waiter

    async def _execute(self, handle) -> Build.Result:
        """Plan the goal's structure, publish it, follow the coordinator's progress on it."""
        goal, result = handle.request, Build.Result()
        try:
            rules = decode(RULES_CODES, goal.rules, 'rules')
            parameters.check('planner', 'robots', goal.robots, 1)
            result.plan_id = self._publish_plan(goal.structure, goal.robots, rules,
                                                goal.tree or self._tree)
        except TermesInputError as exc:
            result.summary = f'goal refused: {exc}'
            self.get_logger().warn(result.summary)
            handle.abort()
            return result
        while True:
            progress = await self._next_progress()
            if handle.is_cancel_requested:
                result.summary = f'stopped following plan {result.plan_id} (the build goes on)'
                handle.canceled()
                return result
            if (progress.state == PlanProgress.STATE_REFUSED_PLAN
                    and f'refusing plan {result.plan_id}' in progress.detail):
                result.summary = f'the coordinator refused plan {result.plan_id}: ' \
                    f'{progress.detail}'
                handle.abort()
                return result
            if progress.plan_id != result.plan_id:
                continue
            handle.publish_feedback(Build.Feedback(progress=progress))
            if progress.state == PlanProgress.STATE_FINISHED:
                break
        result.finished = True
        result.steps_done, result.steps_total = progress.steps_done, progress.steps_total
        result.batches, result.elapsed = progress.batches_total, progress.elapsed
        result.summary = (f'built {goal.structure}: {progress.steps_done} steps in '
                          f'{progress.batches_total} batches, '
                          f'{seconds_of(progress.elapsed):.2f} s')
        handle.succeed()
        return result

    def destroy_node(self) -> None:
        """Stop serving goals before the node goes."""
        self._build_server.destroy()
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> NoReturn:
    """Console entry point ``planner``."""
    common.run(PlannerNode, args)


if __name__ == '__main__':
    main()
