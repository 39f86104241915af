"""Per task, the first of several candidate RMP² graphs whose simulated episode reaches the goal.

No single hand-tuned configuration of the planar arm's prior wins every task: on 1,000 validation
tasks the route prior with the joint grid fails 74; of those, a tuned attractor without the
route, a stronger route pull and a stronger barrier reach 24, and four more variants 5 more
(docs/learning.md, section 8). Which one reaches a task depends on fine details of the stall it meets, so no rule
read off the task picks it; a closed-loop rollout of each does. :class:`RolloutSelector` is that
choice, once per task:

1. **Key.** A task is told apart by the bytes of its goal and obstacles (not the robot's state).
2. **Choice.** The first time a task is seen, its row's current state is taken as the episode's
   start. Each candidate in turn is rolled out from it (``simulate``: the env's own dynamics, the
   candidate's deterministic action, the whole horizon) on the rows no earlier candidate reached
   collision-free; the first that does is the task's choice. Where none does, the candidate with
   the highest simulated return (collisions cost their penalty there) is.
3. **Cache.** The choice is kept (``cache_size`` tasks, the oldest go first), so a rollout, an NPG
   update on the same observations and every later step of the episode use the same candidate.

Every candidate is an RMPflow policy in its own right (PSD leaf metrics, its barriers), and the
choice depends on the task alone, so each episode runs one RMPflow policy from start to end. The
choice is made with the candidates' weights at the time (a learned residual shared by them
changes what a rollout gives); a task seen again after the weights changed keeps its choice.
"""

from __future__ import annotations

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


# simulate(candidate index, observation (B, n_obs)) -> the candidate's outcome from those states
Simulate = Callable[[int, torch.Tensor], RolloutOutcome]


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
        batch = observation.shape[0]
        choice = torch.full((batch,), -1, dtype=torch.long)
        best_return = torch.full((batch,), -torch.inf, dtype=torch.float64)
        best = torch.zeros(batch, dtype=torch.long)
        for candidate in range(self.candidates):
            open_rows = (choice < 0).nonzero().squeeze(1)
            if len(open_rows) == 0:
                break
            outcome = simulate(candidate, observation[open_rows.to(observation.device)])
            success, collided, returns = (t.detach().cpu() for t in outcome)
            reached = success & ~collided
            choice[open_rows[reached]] = candidate
            better = returns.to(torch.float64) > best_return[open_rows]
            best_return[open_rows[better]] = returns.to(torch.float64)[better]
            best[open_rows[better]] = candidate
        return torch.where(choice >= 0, choice, best)

    def clear(self) -> None:
        """Forget every task's choice (say, after the candidates' weights changed)."""
        self._choices.clear()
