"""What the loop knows of each controller on the bus: which command frames and which status
frame are its, its newest command, its READY state and its watchdog.

A rig with one controller has one link; ``[controllers.<name>]`` gives one per controller
(docs/protocol.md, "Several controllers"). All command frames are one ``FrameSet`` (the
loop's command vector, in config order); a link is the run of its frames in that set, so a
controller's command is taken the moment its own frames are complete, whatever the others do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hil.bus.frameset import FrameSet
from hil.rig.watchdog import CommandWatchdog


class ControllerLink:
    """One controller as the loop sees it (attributes, not properties: read in the hot path)."""

    __slots__ = ("name", "command_keys", "status_key", "first", "stop", "values", "received", "latest",
                 "state_slot", "protocol_slot", "state", "status_frames", "seq_latest", "done", "fresh", "watchdog")

    def __init__(self, name: str, commands: FrameSet, command_keys: Sequence[int], status: FrameSet,
                 status_key: int, watchdog: CommandWatchdog, latest: np.ndarray):
        self.name = name
        self.command_keys = tuple(command_keys)
        self.status_key = status_key
        index = [commands.frame_index(k) for k in self.command_keys]
        if not index or index != list(range(index[0], index[0] + len(index))):
            raise ValueError(f"controller {name!r}: its command frames must be one run of the command frames")
        #: its frames are ``first`` to ``stop - 1`` of the command set; ``values`` its signals there
        self.first, self.stop = index[0], index[-1] + 1
        self.values = slice(commands.slot(self.first).start, commands.slot(self.stop - 1).stop)
        #: its part of the command set's vector and of ``latest``, the loop's newest command: views
        #: made once, so taking a command is one copy and no new object
        self.received = commands.values[self.values]
        self.latest = latest[self.values]
        at = status.slot(status.frame_index(status_key))
        names = status.names[at]
        # a status frame without a "state" signal still counts as a heartbeat (READY on arrival);
        # one with a "protocol" signal must state the rig's version (docs/protocol.md#versioning)
        self.state_slot = at.start + names.index("state") if "state" in names else None
        self.protocol_slot = at.start + names.index("protocol") if "protocol" in names else None
        self.state = 0.0
        #: valid status frames (of the rig's protocol version)
        self.status_frames = 0
        #: counter of its newest complete command (-1: none yet)
        self.seq_latest = -1
        #: its command for the step the loop waits on has come
        self.done = False
        #: a new command came in this step (the watchdog is fed with it)
        self.fresh = False
        self.watchdog = watchdog


def make_links(groups: Sequence[tuple[str, Sequence[int], int]] | None, commands: FrameSet, status: FrameSet,
               watchdog: CommandWatchdog, latest: np.ndarray) -> list[ControllerLink]:
    """The links of ``groups`` (name, command frame IDs, status frame ID); None: one controller
    with every command frame and the status frame. One link shares ``watchdog``; several get
    one each, with its timeout (the loop's ``watchdog`` then latches the first trip). ``latest``:
    the loop's newest command, aligned with ``commands``."""
    if not groups:
        return [ControllerLink("controller", commands, commands.ids, status, status.ids[0], watchdog, latest)]
    return [ControllerLink(name, commands, keys, status, status_key,
                           CommandWatchdog(watchdog.timeout_steps, watchdog.timeout_wall_ns), latest)
            for name, keys, status_key in groups]
