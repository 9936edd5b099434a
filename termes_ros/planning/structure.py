"""Height maps (structures): reading, writing, validation, the built-in library, random instances.

A structure is a 2-D numpy array of non-negative integer tower heights, rows x cols. Files come
in five formats, chosen by extension:

- ``.txt``: whitespace-separated integers, one row a line; ``#`` starts a comment;
- ``.csv``: comma-separated integers, one row a line; lines starting with ``#`` are comments;
- ``.json``: ``{"heights": [[...], ...]}`` or a bare matrix; the object may add a ``site``
  (height caps, no-build cells, obstacles, entries: :mod:`termes_ros.planning.site`,
  docs/site.md);
- ``.yaml`` / ``.yml``: the same shapes;
- ``.npy``: a 2-D integer numpy array (no pickles).

Limits (bad input past them is refused with a one-line :class:`TermesInputError`): at most
:data:`MAX_SIDE` rows and columns, heights at most :data:`MAX_HEIGHT`, at most :data:`MAX_PAD`
rings of padding (so a padded grid has at most :data:`MAX_GRID_SIDE` rows and columns), files
at most :data:`MAX_FILE_BYTES` bytes, and regular files only (never a FIFO or a device). They
keep a planning request bounded, not the algorithms.

The built-in library is ``config/structures/<name>.txt`` (see :data:`STRUCTURES_DIR`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import reprlib
import warnings
from numbers import Integral, Real
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from termes_ros.package_files import CONFIG_DIR
from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.files import read_bytes, read_text
from termes_ros.planning.site import SiteSpec, site_spec_from_dict

MAX_SIDE = 64
"""Largest number of rows or columns of a structure."""
MAX_HEIGHT = 64
"""Largest tower height."""
MAX_FILE_BYTES = 1 << 20
"""Largest structure file read (1 MiB; a full 64x64 text matrix takes about 12 KiB)."""
MAX_PAD = MAX_HEIGHT
"""Most rings of zeros around a structure (the default padding is its maximum height)."""
MAX_GRID_SIDE = MAX_SIDE + 2 * MAX_PAD
"""Largest number of rows or columns of a padded grid: of a plan's target, of a world."""

Document = tuple[np.ndarray, SiteSpec | None]
"""A structure file's heights and its site constraints (None: none given)."""

STRUCTURES_DIR = CONFIG_DIR / 'structures'
"""Where the built-in structures live, one ``<name>.txt`` file each: the source tree's
``config/structures``, else the installed ``<prefix>/share/termes_ros/config/structures``."""
STANDARD_STRUCTURES = ('castle', 'four_towers', 'stepped_pyramid', 'cube', 'cross', 'column')
"""The six standard collective-construction structures among the built-in ones (their 6x6
windows in 10x10 files; docs/planning.md section 6)."""


def validate_structure(obj: Any) -> np.ndarray:
    """Check a matrix of tower heights (nested lists or a numpy array) and return it as int64.

    Entries must be integers (a float is accepted only if it is integral and finite, bools
    never); rows must have equal length; sizes and heights within the module limits. Raises
    TermesInputError with a one-line message naming the first offending row or entry.
    O(rows * cols).
    """
    if isinstance(obj, np.ndarray):
        if obj.ndim != 2:
            raise TermesInputError(f'must be a 2-D matrix, got {obj.ndim} dimensions')
        if obj.dtype.kind not in 'iuf':
            raise TermesInputError(f'entries must be integers, got dtype {obj.dtype}')
        _check_size(*obj.shape)
        obj = obj.tolist()
    if obj is None or (isinstance(obj, (list, tuple)) and not obj):
        raise TermesInputError('the matrix is empty')
    rows_ok = isinstance(obj, (list, tuple)) and all(isinstance(r, (list, tuple)) for r in obj)
    if not rows_ok:
        raise TermesInputError('must be a matrix: a list of rows of integers')
    width = len(obj[0])
    _check_size(len(obj), width)
    for r, row in enumerate(obj):
        if len(row) != width:
            raise TermesInputError(
                f'ragged rows: row {r} has {len(row)} entries, row 0 has {width}')
    heights = [[_height(v, r, c) for c, v in enumerate(row)] for r, row in enumerate(obj)]
    return np.array(heights, dtype=np.int64)


def _check_size(rows: int, cols: int) -> None:
    if rows <= 0 or cols <= 0:
        raise TermesInputError('the matrix is empty')
    if rows > MAX_SIDE or cols > MAX_SIDE:
        raise TermesInputError(
            f'the matrix is {rows}x{cols} cells; at most {MAX_SIDE}x{MAX_SIDE} are allowed')


def _height(value: Any, r: int, c: int) -> int:
    where = f'entry [{r}, {c}]'
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
        raise TermesInputError(f'{where} is {_show(value)}, not an integer')
    if not isinstance(value, Integral):
        if not math.isfinite(value) or value != int(value):
            raise TermesInputError(f'{where} is {_show(value)}, not an integer')
        value = int(value)
    if value < 0:
        raise TermesInputError(f'{where} is {value}: heights cannot be negative')
    if value > MAX_HEIGHT:
        raise TermesInputError(f'{where} is {_show(value)}; the maximum height is {MAX_HEIGHT}')
    return int(value)


_SHORT_REPR = reprlib.Repr()
_SHORT_REPR.maxlevel, _SHORT_REPR.maxlist, _SHORT_REPR.maxdict = 1, 4, 2
_SHORT_REPR.maxstring = _SHORT_REPR.maxother = 20


def _show(value: Any) -> str:
    """A short repr, cheap even for a huge nested value (YAML aliases can build those)."""
    return _SHORT_REPR.repr(value)


# --- reading ---------------------------------------------------------------------------------

def _parse_tokens(rows: list[list[str]]) -> list[list[int]]:
    """Turn the text tokens of a ``.txt`` or ``.csv`` file into integers (no floats in text)."""
    out = []
    for r, row in enumerate(rows):
        values = []
        for c, token in enumerate(row):
            try:
                values.append(int(token))
            except ValueError:
                where = f'entry [{r}, {c}]'
                if token.lstrip('+-').isdigit():
                    raise TermesInputError(f'{where} has {len(token)} digits; the maximum height '
                                           f'is {MAX_HEIGHT}') from None
                raise TermesInputError(f'{where} is {_show(token)}, not an integer') from None
        out.append(values)
    return out


def _parse_txt(text: str) -> Document:
    rows = [line.split('#', 1)[0].split() for line in text.splitlines()]
    return validate_structure(_parse_tokens([row for row in rows if row])), None


def _parse_csv(text: str) -> Document:
    lines = [line for line in text.splitlines()
             if line.strip() and not line.lstrip().startswith('#')]
    try:
        rows = [[cell.strip() for cell in row] for row in csv.reader(lines)]
    except csv.Error as exc:
        raise TermesInputError(f'not valid CSV: {exc}') from None
    return validate_structure(_parse_tokens(rows)), None


def _unwrap(data: Any) -> Any:
    if isinstance(data, dict):
        if 'heights' not in data:
            raise TermesInputError('an object needs a "heights" key')
        return data['heights']
    return data


def _site_of(data: Any, shape: tuple[int, int]) -> SiteSpec | None:
    """The site constraints of a JSON or YAML document, if it has a ``site`` object."""
    if isinstance(data, dict) and data.get('site') is not None:
        return site_spec_from_dict(data['site'], shape)
    return None


def _data_reader(load: Callable[[str], Any], name: str, syntax_error: type[Exception],
                 describe: Callable[[Any], str]) -> Callable[[str], Document]:
    """A reader of ``name`` text by ``load``: its syntax errors told by ``describe``, other
    load errors (huge integers, deep nesting) by their first line."""
    def parse(text: str) -> Any:
        try:
            data = load(text)
        except syntax_error as exc:
            raise TermesInputError(f'not {name}: {describe(exc)}') from None
        except (ValueError, RecursionError) as exc:
            raise TermesInputError(f'not usable {name}: {_first_line(exc)}') from None
        heights = validate_structure(_unwrap(data))
        return heights, _site_of(data, heights.shape)
    return parse


def _first_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    line = lines[0] if lines else type(exc).__name__
    return line if len(line) <= 160 else line[:157] + '...'


_parse_json = _data_reader(json.loads, 'JSON', json.JSONDecodeError,
                           lambda exc: f'{exc.msg} at line {exc.lineno}')
_parse_yaml = _data_reader(yaml.safe_load, 'YAML', yaml.YAMLError, _first_line)


_TEXT_READERS: dict[str, Callable[[str], Document]] = {
    '.txt': _parse_txt,
    '.csv': _parse_csv,
    '.json': _parse_json,
    '.yaml': _parse_yaml,
    '.yml': _parse_yaml,
}
FORMATS = tuple(_TEXT_READERS) + ('.npy',)
"""Supported file extensions."""


_NPY_MAGIC = b'\x93NUMPY'
_NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0,
                (2, 0): np.lib.format.read_array_header_2_0}


def _parse_npy(data: bytes) -> np.ndarray:
    """The array in the bytes of a ``.npy`` file, not yet validated.

    The header is checked (2-D, within the size limit, no more data than the file holds) before
    anything is allocated, and object arrays are refused, so a hostile header can make us
    neither allocate nor unpickle.
    """
    if not data.startswith(_NPY_MAGIC):
        raise TermesInputError('not a .npy file (no NUMPY magic)')
    stream = io.BytesIO(data)
    # Warnings (odd literals in a forged header) are errors too: stderr stays one line.
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        try:
            version = np.lib.format.read_magic(stream)
            if version not in _NPY_HEADERS:
                raise ValueError(f'unsupported .npy version {version[0]}.{version[1]}')
            shape, _, dtype = _NPY_HEADERS[version](stream)
        except (ValueError, EOFError, TypeError, OverflowError, Warning) as exc:
            raise TermesInputError(f'not a usable .npy header: {_first_line(exc)}') from None
        if len(shape) != 2:
            raise TermesInputError(f'must be a 2-D matrix, got {len(shape)} dimensions')
        _check_size(*shape)
        if shape[0] * shape[1] * dtype.itemsize > len(data) - stream.tell():
            raise TermesInputError(f'the {shape[0]}x{shape[1]} array data is truncated')
        try:
            array = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, EOFError, TypeError, OverflowError, Warning) as exc:
            raise TermesInputError(f'not a usable .npy array: {_first_line(exc)}') from None
    return array


def read_structure(path: str | Path) -> np.ndarray:
    """Read and validate a structure file; the format comes from the extension.

    Every problem (unreadable, not a regular file, too large, not UTF-8, unparsable, invalid
    matrix) raises a one-line TermesInputError that starts with the file name. A site in the
    file is checked and dropped (:func:`read_structure_and_site` keeps it).
    """
    return read_structure_and_site(path)[0]


def read_structure_and_site(path: str | Path) -> Document:
    """:func:`read_structure`, and the file's site constraints (None when it has none: only a
    JSON or YAML object's ``site`` key holds them)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise TermesInputError(f'structure {path}: unsupported format '
                               f'{ext or "(no extension)"!r}; use one of ' + ', '.join(FORMATS))
    if ext == '.npy':
        data, parse = read_bytes(path, MAX_FILE_BYTES, 'structure'), _parse_npy
    else:
        data, parse = read_text(path, MAX_FILE_BYTES, 'structure'), _TEXT_READERS[ext]
    try:
        if ext == '.npy':
            return validate_structure(parse(data)), None
        return parse(data)
    except TermesInputError as exc:
        raise TermesInputError(f'structure {path}: {exc}') from None


def builtin_names() -> list[str]:
    """Names of the built-in structures, sorted."""
    return sorted(p.stem for p in STRUCTURES_DIR.glob('*.txt'))


def load_structure(source: str | Path) -> np.ndarray:
    """A structure from a file path (any supported format) or the name of a built-in one.

    A source with a supported extension is a path; otherwise a built-in name is tried first.
    """
    return load_structure_and_site(source)[0]


def load_structure_and_site(source: str | Path) -> Document:
    """:func:`load_structure`, and the site constraints of the file (None if it has none)."""
    source = str(source)
    if Path(source).suffix.lower() in FORMATS:
        return read_structure_and_site(source)
    if source in builtin_names():
        return read_structure_and_site(STRUCTURES_DIR / f'{source}.txt')
    if Path(source).exists():
        return read_structure_and_site(source)
    raise TermesInputError(f'unknown structure {source!r}: not a file, not a built-in name '
                           f'({", ".join(builtin_names())})')


# --- writing ---------------------------------------------------------------------------------

def _format_txt(heights: np.ndarray, comment: str | None) -> str:
    width = len(str(int(heights.max())))
    head = ''.join(f'# {line}\n' if line else '#\n' for line in (comment or '').splitlines())
    rows = '\n'.join(' '.join(f'{v:>{width}d}' for v in row) for row in heights.tolist())
    return head + rows + '\n'


def _format_csv(heights: np.ndarray, comment: str | None) -> str:
    out = io.StringIO()
    out.write(''.join(f'# {line}\n' for line in (comment or '').splitlines()))
    csv.writer(out, lineterminator='\n').writerows(heights.tolist())
    return out.getvalue()


def _format_json(heights: np.ndarray, comment: str | None) -> str:
    head = f'"comment": {json.dumps(comment)},\n ' if comment else ''
    rows = ',\n  '.join(json.dumps(row) for row in heights.tolist())
    return '{' + head + '"heights": [\n  ' + rows + '\n]}\n'


def _format_yaml(heights: np.ndarray, comment: str | None) -> str:
    head = ''.join(f'# {line}\n' for line in (comment or '').splitlines())
    return head + 'heights:\n' + ''.join(f'- {row}\n' for row in heights.tolist())


_WRITERS: dict[str, Callable[[np.ndarray, str | None], str]] = {
    '.txt': _format_txt,
    '.csv': _format_csv,
    '.json': _format_json,
    '.yaml': _format_yaml,
    '.yml': _format_yaml,
}


def save_structure(heights: Any, path: str | Path, comment: str | None = None) -> None:
    """Validate ``heights`` and write it to ``path`` in the format of its extension.

    ``comment`` (may span lines) goes into header comments for text formats, a ``comment`` key
    for JSON, and is dropped for ``.npy``.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise TermesInputError(f'cannot write {path}: unsupported format {ext!r}')
    array = validate_structure(heights)
    try:
        if ext == '.npy':
            np.save(path, array)
        else:
            path.write_text(_WRITERS[ext](array, comment))
    except OSError as exc:
        raise TermesInputError(f'cannot write {path}: {exc.strerror or _first_line(exc)}') \
            from None


def describe(heights: np.ndarray) -> str:
    """One line: size, maximum height and number of blocks."""
    rows, cols = heights.shape
    return f'{rows}x{cols} cells, max height {int(heights.max())}, {int(heights.sum())} blocks'


def random_structure(rows: int, cols: int, max_height: int, p_empty: float,
                     rng: np.random.Generator) -> np.ndarray:
    """A random structure as in the paper's Table 1.

    Each cell is empty with probability ``p_empty``, else its height is uniform in
    ``1..max_height``. Draws exactly two arrays from ``rng`` (the emptiness mask, then the
    heights), so a seeded generator gives the same instances on every machine.
    """
    empty = rng.random((rows, cols)) < p_empty
    heights = rng.integers(1, max_height + 1, size=(rows, cols))
    return np.where(empty, 0, heights).astype(np.int64)
