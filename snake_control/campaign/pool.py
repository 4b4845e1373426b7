"""Who runs the trials: the robot's one by one in the main thread (its prompts read stdin), the
simulation's shared by the stacks' worker threads, one per stack.

Ctrl-C ends the trials running (each marks itself incomplete after the gait's safe state) and
starts no more; both return whether the campaign was interrupted.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Sequence

from snake_control.campaign.bookkeeping import Campaign
from snake_control.campaign.operator import Operator
from snake_control.campaign.results import TrialKey
from snake_control.campaign.stack import Stack
from snake_control.nodes.threaded_node import POLL_S


def run_hardware(stack: Stack, campaign: Campaign, todo: list[TrialKey],
                 stop: threading.Event) -> bool:
    """The robot's trials one by one in this thread (stdin prompts); True if interrupted."""
    from snake_control.nodes.runtime import ignore_stop_signals

    operator = Operator(sys.stdin, sys.stdout)
    for key in todo:
        t = time.monotonic()
        try:
            row = stack.run_trial(key, campaign.out, stop, operator, campaign.index[key],
                                  len(campaign.keys))
        except KeyboardInterrupt:  # at a prompt, between trials: nothing is running
            ignore_stop_signals()
            return True
        campaign.record(row, time.monotonic() - t, 1)
        if not row.complete:
            ignore_stop_signals()
            return True
    return False


def run_sim(stacks: Sequence[Stack], campaign: Campaign, todo: list[TrialKey],
            stop: threading.Event) -> bool:
    """The trials shared by the stacks, one worker thread each; True if interrupted."""
    from snake_control.nodes.runtime import ignore_stop_signals

    work: queue.Queue[TrialKey] = queue.Queue()
    for key in todo:
        work.put(key)
    errors: list[BaseException] = []

    def worker(stack: Stack, finished: threading.Event) -> None:
        try:
            while not stop.is_set():
                try:
                    key = work.get_nowait()
                except queue.Empty:
                    return
                t = time.monotonic()
                try:
                    row = stack.run_trial(key, campaign.out, stop)
                except BaseException as exc:  # reported by the main thread
                    errors.append(exc)
                    stop.set()
                    return
                campaign.record(row, time.monotonic() - t, len(stacks))
        finally:
            finished.set()

    # Done events, not Thread.join: a join cut short by Ctrl-C can report a live thread ended.
    done = [threading.Event() for _ in stacks]
    for stack, finished in zip(stacks, done, strict=True):
        threading.Thread(target=worker, args=(stack, finished), daemon=True).start()
    interrupted = False
    try:
        while not all(d.is_set() for d in done):
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        ignore_stop_signals()
        interrupted = True
        stop.set()
        while not all(d.is_set() for d in done):
            time.sleep(POLL_S)
    if errors:
        raise errors[0]
    return interrupted or any(not r.complete for r in campaign.rows.values()
                              if r.key in set(todo))
