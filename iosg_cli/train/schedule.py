"""Where a training run is in its stages: the stage, its epsilon, and when it ends."""

from __future__ import annotations

from dataclasses import dataclass

from iosg_cli.train.dqn_config import StageConfig


@dataclass
class Schedule:
    """The stage schedule of a run (``DQNTrainConfig.stages``) at ``iteration`` motions."""

    stages: list[StageConfig]
    stage_index: int = 0
    stage_start: int = 0            # the iteration the current stage began at
    iteration: int = 0
    epsilon_exponent: float = 1.0   # an actor's: epsilon ** exponent (Ape-X's spread)

    @property
    def done(self) -> bool:
        return self.stage_index >= len(self.stages)

    @property
    def stage(self) -> StageConfig:
        return self.stages[self.stage_index]

    def epsilon(self) -> float:
        """The stage's epsilon, decayed linearly from epsilon_start to epsilon_end over its iterations."""
        s = self.stage
        frac = min(1.0, (self.iteration - self.stage_start) / max(s.iterations, 1))
        value = s.epsilon_start + (s.epsilon_end - s.epsilon_start) * frac
        return value if self.epsilon_exponent == 1.0 else value ** self.epsilon_exponent

    def advance_at_episode_end(self) -> None:
        """Move to the next stage once this one's iterations are done (checked at episode ends)."""
        if not self.done and self.iteration - self.stage_start >= self.stage.iterations:
            self.stage_index += 1
            self.stage_start = self.iteration
