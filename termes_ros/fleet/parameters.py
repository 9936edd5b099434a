"""The nodes' parameters and their legal values, checked in one ROS-free place (start-up, and
any later change of a parameter, call :func:`check`).

Every number must be finite (NaN and infinities are refused); rates and timeouts must be
positive, waits and action times non-negative, counts within their bounds; a frame name is
non-empty.
"""

from __future__ import annotations

import math
from typing import Any

from termes_ros.planning.errors import TermesInputError
from termes_ros.planning.structure import MAX_PAD

POSITIVE = (0.0, False, math.inf)
"""(lowest, lowest allowed, highest): above 0."""
NON_NEGATIVE = (0.0, True, math.inf)
PROBABILITY = (0.0, True, 1.0)

RANGES: dict[str, dict[str, tuple[float, bool, float]]] = {
    'coordinator': {'lease_seconds': POSITIVE, 'progress_rate': POSITIVE,
                    'progress_max_rate': POSITIVE, 'max_claim_wait': NON_NEGATIVE,
                    'confirm_wait': NON_NEGATIVE, 'diagnostics_rate': POSITIVE,
                    'deaf_seconds': NON_NEGATIVE},
    'world': {'publish_rate': POSITIVE, 'marker_rate': POSITIVE, 'block_size': POSITIVE,
              'diagnostics_rate': POSITIVE},
    'agent': {'move_seconds': NON_NEGATIVE, 'pickup_seconds': NON_NEGATIVE,
              'drop_seconds': NON_NEGATIVE, 'claim_wait': NON_NEGATIVE,
              'service_timeout': POSITIVE, 'state_rate': POSITIVE, 'speed_factor': POSITIVE,
              'pause_probability': PROBABILITY, 'pause_seconds': NON_NEGATIVE},
    'planner': {'pad': (-1, True, MAX_PAD), 'search_flips': NON_NEGATIVE,
                'robots': (1, True, 1024)},
}
"""Node name -> parameter -> legal range; parameters not listed take any value of their type."""
NAMES: dict[str, set[str]] = {'world': {'frame_id'}}
"""Node name -> string parameters that name something (a frame): non-empty, no white space."""


def check(node: str, name: str, value: Any, default: Any) -> Any:
    """``value`` of parameter ``name`` of ``node`` as the type of ``default`` (an int is
    accepted for a float), checked against :data:`RANGES`; TermesInputError (one line) if it
    is of the wrong type or out of range."""
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not kind:
        raise TermesInputError(f'{node} parameter {name} must be {kind.__name__}, got '
                               f'{value!r} ({type(value).__name__})')
    if name in NAMES.get(node, ()) and (not value or any(c.isspace() for c in value)):
        raise TermesInputError(f'{node} parameter {name} must be a non-empty name without '
                               f'white space, got {value!r}')
    limits = RANGES.get(node, {}).get(name)
    if limits is None or kind not in (int, float):
        return value
    low, low_ok, high = limits
    if (math.isnan(value) or math.isinf(value) or value < low or (value == low and not low_ok)
            or value > high):
        bound = f'>= {low:g}' if low_ok else f'> {low:g}'
        top = f' and <= {high:g}' if high < math.inf else ''
        raise TermesInputError(f'{node} parameter {name} must be a finite number {bound}{top}, '
                               f'got {value}')
    return value
