"""What ``bench execution`` and ``bench live`` share: the delay profiles and the structures.

Profiles: ``none``; ``speeds`` (per-robot speed factors from U(0.5, 1.5)); ``pauses`` (before
every action a pause with probability 5 %).
"""

from __future__ import annotations

import random
import statistics

import numpy as np

from termes_ros.fleet.execution import Delays
from termes_ros.planning.structure import load_structure, random_structure

PROFILES = ('none', 'speeds', 'pauses')
PAUSE_PROBABILITY = 0.05


def delays_for(profile: str, robots: int, seed: int, pause_units: float) -> Delays:
    """The delays of one profile for ``robots`` robots, from ``seed``."""
    rng = random.Random(seed)
    if profile == 'speeds':
        return Delays([rng.uniform(0.5, 1.5) for _ in range(robots)], seed=seed)
    if profile == 'pauses':
        return Delays((), PAUSE_PROBABILITY, pause_units, seed)
    return Delays()


def slowdown(delays: Delays, robots: int) -> float:
    """Expected time per action relative to the schedule: mean 1 / speed plus mean pause."""
    per_robot = statistics.fmean(1.0 / delays.speed(r) for r in range(robots))
    return per_robot + delays.pause_probability * delays.pause_units


def structures(seed: int) -> dict[str, object]:
    """The benchmark's structures by name."""
    return {'castle': load_structure('castle'),
            'random15': random_structure(15, 15, 8, 0.3, np.random.default_rng(seed)),
            'eiffel_tower': load_structure('eiffel_tower')}
