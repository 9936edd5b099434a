"""Where the package's data files are: ``config/`` of the source tree, else the installed
``<prefix>/share/termes_ros/config`` (setup.py's data_files)."""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve()
_CANDIDATES = [_HERE.parents[1] / 'config']  # the source tree
if len(_HERE.parents) > 4:  # installed: <prefix>/lib/pythonX.Y/site-packages/termes_ros
    _CANDIDATES.append(_HERE.parents[4] / 'share' / 'termes_ros' / 'config')
CONFIG_DIR = next((d for d in _CANDIDATES if d.is_dir()), _CANDIDATES[0])
"""The config directory in use: the source tree's if there is one, else the installed one."""
LOOPBACK_PROFILE = CONFIG_DIR / 'fastdds_udp_localhost.xml'
"""The Fast DDS profile that keeps DDS on UDP over 127.0.0.1, without shared memory
(docs/security.md)."""
