"""Scheduling for the threads the stream's timing rests on (the loop, the mocap reader).

On Linux a thread may run under ``SCHED_FIFO``: it then runs as soon as it wakes, ahead of
every ordinary process, which is what a 100 Hz stream needs on a busy laptop. That needs
root, ``CAP_SYS_NICE`` or an ``rtprio`` limit (``/etc/security/limits.conf``); without it
the thread keeps the ordinary policy and says so once. The kernel's real-time throttling
(by default 95 % of each second) still leaves the rest of the machine its share should a
thread misbehave.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

LOOP_PRIORITY = 10
"""The navigation loop's real-time priority (1-99)."""
MOCAP_PRIORITY = 11
"""The mocap reader's: above the loop, so that a pose is forwarded the moment it arrives
(a few hundred microseconds of work per frame)."""


def make_realtime(priority: int) -> bool:
    """Run the calling thread under ``SCHED_FIFO`` at ``priority``; False where the OS
    refuses (no privilege, or not Linux)."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError:
        return False
    return True


@contextlib.contextmanager
def realtime(priority: int) -> Iterator[bool]:
    """The calling thread under ``SCHED_FIFO`` at ``priority`` inside the block (where
    allowed: the value says whether it is), its own policy again after it."""
    if not hasattr(os, "sched_getscheduler"):
        yield False
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    granted = make_realtime(priority)
    try:
        yield granted
    finally:
        if granted:
            os.sched_setscheduler(0, policy, param)
