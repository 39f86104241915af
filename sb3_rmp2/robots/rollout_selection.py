"""Per task, the first of several candidate RMP² graphs whose simulated episode reaches the goal.

No single hand-tuned configuration of the planar arm's prior wins every task: on 1,000 validation
tasks the route prior with the joint grid fails 74; of those, a tuned attractor without the
route, a stronger route pull and a stronger barrier reach 24, and four more variants 5 more
(docs/learning.md, section 8). Which one reaches a task depends on fine details of the stall it meets, so no rule
read off the task picks it; a closed-loop rollout of each does. :class:`RolloutSelector` is that
choice, once per task:

1. **Key.** A task is told apart by the bytes of its goal and obstacles (not the robot's state).
2. **Choice.** The first time a task is seen, its row's current state is taken as the episode's
   start, and candidates are rolled out from it (``simulate``: the env's own dynamics, the
   candidate's deterministic action, the whole horizon). The first candidate in order that reaches
   the goal collision-free is the task's choice; where none does, the one with the highest
   simulated return (collisions cost their penalty there). The first candidate is rolled out on
   every new task; the others, on the tasks it did not reach, all in one batch: a solve costs
   about as much for a few rows as for many, so one rollout of the rest is cheaper than one each.
3. **Cache.** The choice is kept (``cache_size`` tasks, the oldest go first), so a rollout, an NPG
   update on the same observations and every later step of the episode use the same candidate.
   An evaluation chooses apart (:meth:`RolloutSelector.isolated`, which the planned graph's
   ``evaluating`` enters): its tasks come back at the next evaluation with other weights.

Every candidate is an RMPflow policy in its own right (PSD leaf metrics, its barriers), and the
choice depends on the task alone, so each episode runs one RMPflow policy from start to end. The
choice is made with the candidates' weights at the time (a learned residual shared by them
changes what a rollout gives); a task seen again after the weights changed keeps its choice.
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Callable
from typing import NamedTuple

import torch

from sb3_rmp2.envs.checks import check_fields, integer

__all__ = ["RolloutOutcome", "RolloutSelector"]


class RolloutOutcome(NamedTuple):
    """What a simulated episode gave each row: ``(B,)`` each."""

    success: torch.Tensor  # bool: within the goal tolerance at the last step
    collided: torch.Tensor  # bool: any step collided
    returns: torch.Tensor  # float64: the episode's return


# simulate(candidates (B,) long, observation (B, n_obs)) -> each row's outcome, run as its candidate
Simulate = Callable[[torch.Tensor, torch.Tensor], RolloutOutcome]


class RolloutSelector:
    """The candidate each task runs, chosen once per task by simulated rollouts (module docstring).

    :param candidates: how many candidates there are (indices ``0 .. candidates - 1``, tried in order).
    :param cache_size: tasks whose choice is kept.
    """

    def __init__(self, candidates: int, cache_size: int = 65536) -> None:
        self.candidates, self.cache_size = candidates, cache_size
        check_fields(self, {"candidates": integer(1), "cache_size": integer(1)})
        self._choices: OrderedDict[bytes, int] = OrderedDict()

    def choose(self, observation: torch.Tensor, scene: torch.Tensor, simulate: Simulate) -> torch.Tensor:
        """The candidate of each row, ``(B,)`` long.

        :param observation: ``(B, n_obs)``: the rows' states (the start, for a task not seen yet).
        :param scene: ``(B, s)``: what tells the rows' tasks apart (goal and obstacles).
        :param simulate: rolls a candidate out from a batch of observations.
        """
        keys = [row.numpy().tobytes() for row in scene.detach().to("cpu", torch.float64)]
        missing = list(dict.fromkeys(key for key in keys if key not in self._choices))
        if missing:
            first = {key: row for row, key in reversed(list(enumerate(keys)))}
            rows = torch.tensor([first[key] for key in missing], device=observation.device)
            for key, choice in zip(missing, self._first_reaching(observation[rows], simulate).tolist(), strict=True):
                self._choices[key] = choice
        for key in keys:
            self._choices.move_to_end(key)
        choices = torch.tensor([self._choices[key] for key in keys], device=observation.device)
        while len(self._choices) > max(self.cache_size, len(set(keys))):
            self._choices.popitem(last=False)
        return choices

    def _first_reaching(self, observation: torch.Tensor, simulate: Simulate) -> torch.Tensor:
        """``(B,)``: the first candidate that reaches each row collision-free, else the best return."""
        batch, device = observation.shape[0], observation.device
        first = simulate(torch.zeros(batch, dtype=torch.long, device=device), observation)
        success, collided, returns = (t.detach().cpu() for t in first)
        choice = torch.where(success & ~collided, 0, -1)
        open_rows = (choice < 0).nonzero().squeeze(1)
        if self.candidates == 1 or len(open_rows) == 0:
            return choice.clamp(min=0)
        # The other candidates on the open rows, together: candidate c's row r at (c - 1) * n_open + r.
        later = torch.arange(1, self.candidates).repeat_interleave(len(open_rows))
        rows = open_rows.repeat(self.candidates - 1)
        rest = simulate(later.to(device), observation[rows.to(device)])
        success, collided, rest_returns = (t.detach().cpu().view(self.candidates - 1, -1) for t in rest)
        reached = success & ~collided  # (candidates - 1, n_open)
        all_returns = torch.cat((returns[open_rows].to(torch.float64).unsqueeze(0), rest_returns.to(torch.float64)))
        first_reached = torch.where(reached.any(0), reached.long().argmax(0) + 1, all_returns.argmax(0))
        choice[open_rows] = first_reached
        return choice

    @contextlib.contextmanager
    def isolated(self):
        """Inside, choices start from an empty cache and are forgotten on leaving; the choices made
        before are kept as they were. An evaluation during training sees its tasks again at the
        next one, after the weights changed: a choice kept from then would be stale (session 54
        found train.py's evaluation history doing that to the first 20 test tasks)."""
        kept, self._choices = self._choices, OrderedDict()
        try:
            yield self
        finally:
            self._choices = kept

    def clear(self) -> None:
        """Forget every task's choice (say, after the candidates' weights changed)."""
        self._choices.clear()
