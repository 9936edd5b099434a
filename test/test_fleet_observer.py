"""The rule observer flags exactly the executions that break the rules in force."""

from __future__ import annotations

from termes_ros.fleet.observer import Execution, RuleObserver
from termes_ros.planning.schedule import DAG, PAPER

BATCH_OF = [0, 0, 1, 1]
PREDS = [[], [], [0], [1, 2]]
WORLD_ORDER = [0, 1, 2, 3]


def _observer(rules, runs, world_order=WORLD_ORDER):
    observer = RuleObserver(rules, 4, BATCH_OF, PREDS)
    for sid, rid, start, end in runs:
        observer.record(Execution(sid, rid, start, end))
    observer.record_world_order(world_order)
    return observer


SERIAL = [(0, 'a', 0.0, 1.0), (1, 'b', 0.5, 1.2), (2, 'a', 1.3, 2.0), (3, 'b', 2.1, 3.0)]


def test_a_clean_run_has_no_problems():
    for rules in (PAPER, DAG):
        observer = _observer(rules, SERIAL)
        assert observer.rule_violations() == [] and observer.count_problems() == []
        assert observer.order() == [0, 1, 2, 3]


def test_paper_flags_overlap_across_batches():
    runs = [(0, 'a', 0.0, 1.0), (1, 'b', 0.5, 1.2), (2, 'a', 1.1, 2.0), (3, 'b', 2.1, 3.0)]
    violations = _observer(PAPER, runs).rule_violations()
    assert len(violations) == 1 and 'steps 1 (batch 0) and 2 (batch 1)' in violations[0]


def test_dag_lets_steps_overlap_but_not_reorder_block_operations():
    overlapping = [(0, 'a', 0.0, 1.0), (1, 'b', 0.5, 1.2), (2, 'a', 1.1, 2.0), (3, 'b', 1.5, 3.0)]
    assert _observer(DAG, overlapping).rule_violations() == []
    violations = _observer(DAG, overlapping, [0, 1, 3, 2]).rule_violations()
    assert violations == ['step 3 moved its block before its predecessor 2 did']


def test_both_rules_flag_a_step_the_world_did_before_its_predecessor():
    for rules in (PAPER, DAG):
        assert _observer(rules, SERIAL, [1, 0, 3]).rule_violations() == [
            'step 3 moved its block before its predecessor 2 did']


def test_a_block_the_world_moved_for_a_step_outside_the_plan_is_flagged():
    violations = _observer(DAG, SERIAL, WORLD_ORDER + [7]).rule_violations()
    assert violations == ['the world moved a block for step 7, which is not in the plan']


def test_the_latest_world_record_replaces_the_earlier_one():
    observer = _observer(DAG, SERIAL, [0, 1, 3])
    observer.record_world_order(WORLD_ORDER)
    assert observer.rule_violations() == []


def test_counts_flag_repeats_and_missing_steps():
    runs = SERIAL[:3] + [(2, 'b', 2.1, 2.5), (9, 'b', 3.0, 3.1)]
    problems = _observer(PAPER, runs).count_problems()
    assert 'step 2 executed 2 times' in problems
    assert 'step 9 is not in the plan' in problems
    assert '1 steps never executed' in problems


def test_the_same_report_seen_twice_counts_once():
    observer = _observer(DAG, SERIAL + SERIAL[:1])
    assert len(observer.executions) == 4 and observer.count_problems() == []
