"""A small disk that can be filled on purpose: a tmpfs in this process's own mount namespace.

``termes bench faults`` keeps the world's and the coordinator's journals on one, fills it in
mid-build and frees it again. The namespace is private (``unshare(CLONE_NEWNS)`` and every mount
made private), so the tmpfs is seen by this process and the nodes it starts only, and goes away
with them; nothing is mounted on the host. Needs root (CAP_SYS_ADMIN).
"""

from __future__ import annotations

import ctypes
import errno
import os
from pathlib import Path
import subprocess

CLONE_NEWNS = 0x00020000
FILLER = 'filler'
CHUNK = 1 << 20


def private_mounts() -> str:
    """Move this process into a mount namespace of its own whose mounts propagate nowhere;
    '' when done, else why not (not root, unshare refused). Call it before any thread that
    starts processes exists: only the calling thread and its children get the namespace."""
    if os.geteuid() != 0:
        return 'needs root (a tmpfs in a private mount namespace)'
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNS) != 0:
        return f'unshare(CLONE_NEWNS) refused: {os.strerror(ctypes.get_errno())}'
    done = subprocess.run(['mount', '--make-rprivate', '/'], capture_output=True, text=True)
    if done.returncode != 0:
        return f'mount --make-rprivate / failed: {done.stderr.strip()}'
    return ''


class SmallDisk:
    """A tmpfs of ``size`` (mount syntax, '16m') at ``path``, inside the private namespace."""

    def __init__(self, path: Path, size: str) -> None:
        self.path = path
        path.mkdir(parents=True, exist_ok=True)
        subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'termes-disk', str(path)],
                       check=True, capture_output=True)

    def fill(self) -> None:
        """Write zeros until the disk is full."""
        zeros = bytes(CHUNK)
        with open(self.path / FILLER, 'wb', buffering=0) as f:
            try:
                while True:
                    f.write(zeros)
            except OSError as exc:
                if exc.errno != errno.ENOSPC:
                    raise

    def free(self) -> None:
        """Remove what :meth:`fill` wrote."""
        (self.path / FILLER).unlink(missing_ok=True)

    def unmount(self) -> None:
        """Unmount it (its files go with it)."""
        subprocess.run(['umount', '-l', str(self.path)], capture_output=True)
