"""Push-grasp DQN: Q-maps (K, H, W) for PUSH and GRASP from the (S, R, G, B, D) heightmaps."""

from iosg_cli.models.dqn.configuration_dqn import DQNConfig  # noqa: F401
from iosg_cli.models.dqn.modeling_dqn import DQNModel, build_state, load_dqn, save_dqn  # noqa: F401
