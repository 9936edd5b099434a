"""Fuzz the CLI with malformed structure and plan files: exit code 2 and one stderr line, always.

Every generated file is malformed by construction (the strategies never produce a valid
structure or a well-formed plan), so the only acceptable outcome is ``termes: error: ...`` on a
single line and exit code 2: no traceback, no planning, no second line. Most cases run
in-process through :func:`termes_ros.cli.main.main`; a few run as real processes.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
from pathlib import Path
import subprocess
import sys
import tempfile

from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import yaml

from termes_ros.cli.main import main
from termes_ros.planning.plan import plan_to_dict
from termes_ros.planning.planner import make_plan
from termes_ros.planning.structure import MAX_HEIGHT, MAX_SIDE

REPO = Path(__file__).resolve().parents[1]
FUZZ = settings(max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])
TEXT_EXTS = ('.txt', '.csv', '.json', '.yaml')


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_rejected(verb: str, name: str, content: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(content)
        code, out, err = run_cli([verb, str(path)])
    assert code == 2, (name, content[:200], out, err)
    assert out == ''
    assert err.startswith('termes: error: ') and err.count('\n') == 1 and err.endswith('\n'), err


# --- structure files ---------------------------------------------------------------------------

def render(matrix: list[list[object]], ext: str) -> bytes:
    """``matrix`` (of any values) written in the syntax of ``ext``."""
    if ext == '.txt':
        return ''.join(' '.join(map(str, row)) + '\n' for row in matrix).encode()
    if ext == '.csv':
        return ''.join(','.join(map(str, row)) + '\n' for row in matrix).encode()
    if ext == '.json':
        return json.dumps(matrix).encode()
    return yaml.safe_dump(matrix).encode()


valid_matrices = st.integers(1, 6).flatmap(lambda cols: st.lists(
    st.lists(st.integers(0, 5), min_size=cols, max_size=cols), min_size=1, max_size=6))

bad_values = st.one_of(
    st.integers(MAX_HEIGHT + 1, 10 ** 30),
    st.integers(-10 ** 6, -1),
    st.floats(-1e6, 1e6).filter(lambda x: x != math.floor(x)),
    st.sampled_from([math.nan, math.inf, -math.inf, True, False, None, 'x', 'abc', '1e',
                     '--1', '0x1', [1]]),
)


@st.composite
def bad_structure_files(draw: st.DrawFn) -> tuple[str, bytes]:
    """(file name, content) of a structure file that is malformed in one way."""
    kind = draw(st.sampled_from(['value', 'ragged', 'wide', 'utf8', 'empty', 'truncated',
                                 'npy_bytes', 'npy_content', 'npy_truncated']))
    ext = draw(st.sampled_from(TEXT_EXTS))
    matrix = draw(valid_matrices)
    if kind == 'value':
        r = draw(st.integers(0, len(matrix) - 1))
        c = draw(st.integers(0, len(matrix[0]) - 1))
        matrix[r][c] = draw(bad_values)
        return f'bad{ext}', render(matrix, ext)
    if kind == 'ragged':
        matrix.append(draw(st.lists(st.integers(0, 5), min_size=len(matrix[0]) + 1,
                                    max_size=len(matrix[0]) + 3)))
        return f'ragged{ext}', render(draw(st.permutations(matrix)), ext)
    if kind == 'wide':
        return f'wide{ext}', render([[1] * (MAX_SIDE + 1)] * len(matrix), ext)
    if kind == 'utf8':
        data = render(matrix, ext)
        cut = draw(st.integers(0, len(data)))
        return f'latin{ext}', data[:cut] + draw(st.sampled_from([b'\xff', b'\xc3', b'\xe9']))\
            + data[cut:]
    if kind == 'empty':
        return f'empty{ext}', draw(st.sampled_from([b'', b'\n', b'  \n\n', b'# nothing\n']))
    if kind == 'truncated':
        data = json.dumps(draw(st.sampled_from([matrix, {'heights': matrix}]))).encode()
        return 'cut.json', data[:draw(st.integers(0, len(data) - 1))]
    if kind == 'npy_bytes':
        head = draw(st.sampled_from([b'', b'\x93NUMPY', b'\x93NUMPY\x01\x00', b'PK\x03\x04']))
        return 'garbage.npy', head + draw(st.binary(max_size=300))
    array = np.array(matrix)
    if kind == 'npy_content':
        array = draw(st.sampled_from([array + 0.5, array - 1 - array.max(), array > 0,
                                      array.reshape(-1), array[None], array.astype(str),
                                      np.full((MAX_SIDE + 1, 1), 1)]))
    stream = io.BytesIO()
    np.save(stream, array)
    data = stream.getvalue()
    if kind == 'npy_truncated':
        data = data[:draw(st.integers(0, len(data) - 1))]
    return 'bad.npy', data


@FUZZ
@given(bad_structure_files())
@example(('zip.npy', b'PK\x03\x04 not a zip'))
@example(('magic.npy', b'\x93NUMPY'))
@example(('deep.json', b'[' * 100000))
@example(('deep.yaml', b'[' * 600))
def test_malformed_structure_files_are_one_line_errors(case: tuple[str, bytes]):
    assert_rejected('plan', *case)


# --- plan files --------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def plan_dict() -> dict:
    return plan_to_dict(make_plan([[1, 2], [0, 1]]))


TOP_KEYS = ('format', 'structure', 'pad', 'target', 'entries', 'parent', 'steps')
STEP_KEYS = ('id', 'wave', 'op', 'cell', 'path')
WRONG_TYPES = st.sampled_from(['x', '1', 1.5, None, True, {}, {'a': 1}])


@st.composite
def plan_corruptions(draw: st.DrawFn, plan: dict) -> dict:
    """A copy of ``plan`` with one malformation drawn at random."""
    data = copy.deepcopy(plan)
    rows, cols = len(data['target']), len(data['target'][0])
    step = draw(st.sampled_from(data['steps']))
    kind = draw(st.sampled_from(['drop_key', 'drop_step_key', 'wrong_type', 'wrong_step_type',
                                 'cell_outside', 'path_outside', 'entry_outside',
                                 'parent_outside', 'bad_value']))
    if kind == 'drop_key':
        del data[draw(st.sampled_from(TOP_KEYS))]
    elif kind == 'drop_step_key':
        del step[draw(st.sampled_from(STEP_KEYS))]
    elif kind == 'wrong_type':
        key = draw(st.sampled_from(TOP_KEYS))
        data[key] = draw(WRONG_TYPES)
    elif kind == 'wrong_step_type':
        step[draw(st.sampled_from(STEP_KEYS))] = draw(WRONG_TYPES)
    elif kind in ('cell_outside', 'path_outside', 'entry_outside', 'parent_outside'):
        outside = draw(st.sampled_from([[rows, 0], [0, cols], [-1, 0], [0, -1],
                                        [10 ** 12, 3], [0], [0, 0, 0]]))
        if kind == 'cell_outside':
            step['cell'] = outside
        elif kind == 'path_outside':
            step['path'] = step['path'] + [outside]
        elif kind == 'entry_outside':
            data['entries'] = [outside]
        else:
            data['parent'][0] = data['parent'][0][:2] + outside
    else:
        key, value = draw(st.sampled_from([
            ('format', 'termes-plan/2'), ('pad', data['pad'] + 1), ('pad', -1),
            ('structure', [[1, 2], [3]]), ('structure', []), ('target', [[-1]]),
            ('entries', []), ('steps', [None]), ('parent', [[0, 0]]),
            ('stats', {'score': 'high'})]))
        data[key] = value
    return data


@FUZZ
@given(data=st.data())
def test_malformed_plan_files_are_one_line_errors(plan_dict: dict, data: st.DataObject):
    corrupted = data.draw(plan_corruptions(plan_dict))
    assert_rejected('check', 'plan.json', json.dumps(corrupted).encode())


@FUZZ
@given(cut=st.integers(0, 10 ** 6), junk=st.binary(max_size=64))
def test_truncated_or_binary_plan_files_are_one_line_errors(plan_dict: dict, cut: int,
                                                            junk: bytes):
    text = json.dumps(plan_dict).encode()
    assert_rejected('check', 'plan.json', text[:cut % len(text)])
    assert_rejected('check', 'plan.json', b'\xff' + junk)


def node_paths(tree: object, path: tuple = ()) -> list[tuple]:
    """Every key/index path into a decoded JSON document."""
    items = tree.items() if isinstance(tree, dict) else (
        enumerate(tree) if isinstance(tree, list) else ())
    return [path] + [p for key, value in items for p in node_paths(value, path + (key,))]


ANY_VALUES = st.sampled_from([0, 1, -1, 10 ** 20, 1.5, math.nan, True, None, 'x', 'add',
                              'remove', [], {}, [0, 0], [[0, 0]], [[1]], [10 ** 20, 0]])


@FUZZ
@given(data=st.data())
def test_any_mutation_gives_a_verdict_or_a_one_line_error(plan_dict: dict,
                                                          data: st.DataObject):
    """Random edits anywhere (valid or not): exit 0/1 with one stdout line, or 2 with one on
    stderr; never a traceback."""
    corrupted = copy.deepcopy(plan_dict)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(node_paths(corrupted)[1:]))
        parent = corrupted
        for key in path[:-1]:
            parent = parent[key]
        if isinstance(parent, dict) and data.draw(st.booleans()):
            del parent[path[-1]]
        else:
            # A copy: sampled_from hands out the same list objects every time, so a later edit
            # inside this value could write it into itself (a cyclic document) or change
            # ANY_VALUES for the examples after this one.
            parent[path[-1]] = copy.deepcopy(data.draw(ANY_VALUES))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'plan.json'
        path.write_text(json.dumps(corrupted))
        code, out, err = run_cli(['check', str(path)])
    assert code in (0, 1, 2)
    assert (err if code == 2 else out).count('\n') == 1
    assert (out if code == 2 else err) == ''


def test_pathological_plan_json(plan_dict: dict):
    assert_rejected('check', 'deep.json', b'[' * 100000)
    assert_rejected('check', 'big.json', b'{"format": ' + b'9' * 5000 + b'}')
    assert_rejected('check', 'list.json', b'[]')


# --- real processes ----------------------------------------------------------------------------

@pytest.mark.parametrize('verb, name, content', [
    ('plan', 'nan.json', b'[[1, NaN]]'),
    ('plan', 'garbage.npy', b'\x93NUMPY\x01\x00\xff\xff' + bytes(range(200))),
    ('check', 'plan.json', b'{"format": "termes-plan/1", "steps": ['),
])
def test_real_process_prints_one_line_and_exits_2(
        tmp_path: Path, verb: str, name: str, content: bytes):
    path = tmp_path / name
    path.write_bytes(content)
    proc = subprocess.run([sys.executable, '-m', 'termes_ros.cli.main', verb, str(path)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ''
    assert proc.stderr.startswith('termes: error: ') and proc.stderr.count('\n') == 1
