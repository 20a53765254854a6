"""A queue of tasks grouped by scene, shared by the process pool
(:mod:`experiments.process_pool`) and the Ray runner (:mod:`experiments.ray_pool`): a worker
that asks for work gets a task of the scene it holds while that scene has any left, so that
each house is built by as few workers as possible (a house costs about a second to build)."""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Callable, Hashable
from typing import Any


class GroupedQueue:
    """Tasks by group (a scene): :meth:`pop` prefers the caller's last group, else takes
    from the group with the most tasks left (ties: the first seen)."""

    def __init__(self, items: list[tuple[int, Any]], group: Callable[[Any], Hashable]):
        self.group = group
        self._groups: OrderedDict[Hashable, deque] = OrderedDict()
        for item in items:
            self._groups.setdefault(group(item[1]), deque()).append(item)

    def __len__(self) -> int:
        return sum(len(q) for q in self._groups.values())

    def pop(self, preferred: Hashable | None) -> tuple[int, Any] | None:
        if preferred in self._groups and self._groups[preferred]:
            q = self._groups[preferred]
        else:
            q = max(self._groups.values(), key=len, default=None)
            if not q:
                return None
        return q.popleft()

    def push_front(self, item: tuple[int, Any]) -> None:
        self._groups.setdefault(self.group(item[1]), deque()).appendleft(item)
