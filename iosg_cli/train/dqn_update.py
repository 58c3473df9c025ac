"""The DQN learning step of VPG / GTI: Huber loss on the executed action's Q, target network, PER weights.

The Q-learning target of a transition is
``y = r + gamma * max_a' Q_target(s', a')`` where the maximum runs over both
primitives, all K rotations and all pixels of the target network's Q-maps on
the next state, and is 0 when the episode ended (``done``). The loss is the
Huber loss between y and the online network's Q at the executed primitive,
rotation and pixel only, weighted by the prioritised replay's importance
weights.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch.nn import functional as F

from iosg_cli.models.dqn.modeling_dqn import DQNModel, build_state
from iosg_cli.train.replay import expand_state


@dataclass
class DQNUpdateConfig:
    """Hyper-parameters of the DQN learning step (VPG / GTI values unless noted)."""

    gamma: float = 0.5             # discount
    lr: float = 5e-4               # Adam learning rate
    weight_decay: float = 2e-5     # L2 weight decay, as VPG
    huber_delta: float = 1.0
    batch_size: int = 4
    target_sync: int = 50          # copy the online weights to the target network every this many updates
    grad_clip: float = 10.0        # max gradient norm; 0 disables
    per_beta: float = 0.4          # importance-sampling exponent for the prioritised replay's weights
    grasp_symmetry: bool = False   # also fit each grasp at rotation r + K/2: the same grasp for parallel jaws
    double_dqn: bool = False       # the online network picks the next action, the target network values it
    stored_future: bool = False    # use each transition's ``future`` (its next state's value, computed once when
                                   # it was recorded, as VPG does) instead of a target-network pass per update

    def to_dict(self) -> dict:
        return asdict(self)


def make_optimizer(model: torch.nn.Module, cfg: DQNUpdateConfig) -> torch.optim.Adam:
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def make_target(model: DQNModel) -> DQNModel:
    """A frozen copy of ``model`` to compute targets with."""
    target = copy.deepcopy(model)
    sync_target(model, target)
    return target


def sync_target(model: torch.nn.Module, target_model: torch.nn.Module) -> None:
    """Copy the online weights into the target network (kept in eval mode, without gradients)."""
    target_model.load_state_dict(model.state_dict())
    target_model.eval()
    for p in target_model.parameters():
        p.requires_grad_(False)


def _state_tensor(state) -> torch.Tensor:
    if isinstance(state, dict):
        return build_state(*expand_state(state))
    return torch.as_tensor(np.asarray(state, np.float32))


def collate(transitions: list[dict], device=None, next_states: bool = True) -> dict:
    """A batch of tensors from replay transitions (states as (5, H, W) arrays or :func:`compact_state` dicts);
    ``next_states=False`` leaves them out (targets from stored future values need none)."""
    def stack(key):
        return torch.stack([_state_tensor(t[key]) for t in transitions]).to(device)

    batch = {}
    if all("future" in t for t in transitions):
        batch["future"] = torch.as_tensor([float(t["future"]) for t in transitions], dtype=torch.float32,
                                          device=device)
    if next_states:
        batch["next_state"] = stack("next_state")
    return {**batch, "state": stack("state"),
            "action": torch.as_tensor(np.stack([np.asarray(t["action"], np.int64) for t in transitions]),
                                      device=device),
            "reward": torch.as_tensor([float(t["reward"]) for t in transitions], dtype=torch.float32, device=device),
            "done": torch.as_tensor([bool(t["done"]) for t in transitions], dtype=torch.bool, device=device)}


def _all_q(model: DQNModel, states: torch.Tensor) -> torch.Tensor:
    """Both heads' Q-maps of each state flattened into one row: (B, 2 * K * H * W), in eval mode."""
    was_training = model.training
    model.eval()
    q_push, q_grasp = model(states)
    model.train(was_training)
    return torch.cat([q_push.flatten(1), q_grasp.flatten(1)], 1)


@torch.no_grad()
def td_targets(target_model: DQNModel, rewards: torch.Tensor, next_states: torch.Tensor, dones: torch.Tensor,
               gamma: float, online_model: DQNModel | None = None) -> torch.Tensor:
    """y = r + gamma * max over both heads, rotations and pixels of Q_target(s'); y = r where done. Shape (B,).

    With ``online_model`` (double DQN, van Hasselt et al. 2016) the future value is Q_target(s', a*) at the
    online network's best action a*, which curbs the overestimation of a maximum over 2 x K x H x W noisy values.
    """
    rewards = torch.as_tensor(rewards, dtype=torch.float32)
    dones = torch.as_tensor(dones, dtype=torch.bool, device=rewards.device)
    future = torch.zeros_like(rewards)
    live = torch.nonzero(~dones).flatten()
    if live.numel():
        nxt = next_states[live.to(next_states.device)].float()
        q_target = _all_q(target_model, nxt)
        if online_model is None:
            best = q_target.amax(1)
        else:
            choice = _all_q(online_model, nxt).argmax(1, keepdim=True)
            best = q_target.gather(1, choice.to(q_target.device))[:, 0]
        future[live] = best.to(future.device, future.dtype)
    return rewards + gamma * future


@torch.no_grad()
def future_value(target_model: DQNModel, next_state, online_model: DQNModel | None = None) -> float:
    """max_a' Q_target(s', a') of one next state (a (5, H, W) array or compact dict): what ``stored_future`` keeps."""
    nxt = _state_tensor(next_state)[None].to(target_model.device)
    zero = torch.zeros(1, device=nxt.device)
    return float(td_targets(target_model, zero, nxt, torch.zeros(1, dtype=torch.bool, device=nxt.device), 1.0,
                            online_model=online_model)[0])


def executed_q(model: DQNModel, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Q of each executed action (primitive, r, i, j): (B,), with gradients (one rotation per state)."""
    actions = actions.long()
    q_push, q_grasp = model(states, rotations=actions[:, 1])
    rows = torch.arange(actions.shape[0], device=q_push.device)
    i, j = actions[:, 2].to(q_push.device), actions[:, 3].to(q_push.device)
    return torch.where(actions[:, 0].to(q_push.device) == 0, q_push[rows, i, j], q_grasp[rows, i, j])


def _fit_loss(model: DQNModel, states: torch.Tensor, actions: torch.Tensor, y: torch.Tensor, wt: torch.Tensor,
              cfg: DQNUpdateConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """(weighted mean Huber loss of Q(s, a) against y, Q of the first B actions); grasps also fitted at
    r + K/2 with ``grasp_symmetry`` (the same grasp for parallel jaws)."""
    n = actions.shape[0]
    fit_states, fit_actions, fit_y, fit_w = states, actions, y, wt
    if cfg.grasp_symmetry:
        rows = torch.nonzero(actions[:, 0] == 1).flatten()
        if rows.numel():
            mirrored = actions[rows].clone()
            mirrored[:, 1] = (mirrored[:, 1] + model.config.num_rotations // 2) % model.config.num_rotations
            fit_states, fit_actions = torch.cat([states, states[rows]]), torch.cat([actions, mirrored])
            fit_y, fit_w = torch.cat([y, y[rows]]), torch.cat([wt, wt[rows]])
    q_all = executed_q(model, fit_states, fit_actions)
    per_sample = F.huber_loss(q_all, fit_y, reduction="none", delta=cfg.huber_delta)
    return (per_sample * fit_w).mean(), q_all[:n]


def _check_pixels(states: torch.Tensor, actions: torch.Tensor) -> None:
    h, w = states.shape[-2:]
    i, j = actions[:, 2], actions[:, 3]
    if bool((i < 0).any() or (i >= h).any() or (j < 0).any() or (j >= w).any()):
        raise ValueError(f"action pixels must lie inside the {h}x{w} heightmap")


def td_loss(model: DQNModel, target_model: DQNModel, batch, cfg: DQNUpdateConfig, weights=None) -> dict:
    """The TD loss of a batch (a tensor, not yet stepped) with its targets, Q and TD errors."""
    device = model.device
    if isinstance(batch, (list, tuple)):
        batch = collate(list(batch), device, next_states=not cfg.stored_future)
    states = batch["state"].to(device)
    actions = torch.as_tensor(batch["action"]).to(device)
    _check_pixels(states, actions)
    rewards = torch.as_tensor(batch["reward"], dtype=torch.float32).to(device)
    dones = torch.as_tensor(batch["done"]).to(device)
    if cfg.stored_future:
        if "future" not in batch:
            raise ValueError("stored_future is set but the batch has no 'future' values")
        y = rewards + cfg.gamma * torch.where(dones, 0.0, torch.as_tensor(batch["future"]).to(device).float())
    else:
        y = td_targets(target_model, rewards, batch["next_state"].to(device), dones, cfg.gamma,
                       online_model=model if cfg.double_dqn else None)
    model.train()
    wt = torch.ones_like(y) if weights is None else torch.as_tensor(np.asarray(weights), dtype=torch.float32,
                                                                    device=device)
    loss, q = _fit_loss(model, states, actions, y, wt, cfg)
    return {"loss": loss, "td_errors": (y - q.detach()).cpu().numpy().astype(np.float32),
            "q": q.detach().cpu().numpy().astype(np.float32), "target": y.cpu().numpy().astype(np.float32)}


def label_loss(model: DQNModel, items: list[dict], cfg: DQNUpdateConfig) -> torch.Tensor:
    """Huber loss of Q at each labelled try against its reward (a try has no future value)."""
    device = model.device
    states = torch.stack([_state_tensor(t["state"]) for t in items]).to(device)
    actions = torch.as_tensor(np.stack([np.asarray(t["action"], np.int64) for t in items]), device=device)
    _check_pixels(states, actions)
    y = torch.as_tensor([float(t["reward"]) for t in items], dtype=torch.float32, device=device)
    model.train()
    loss, _ = _fit_loss(model, states, actions, y, torch.ones_like(y), cfg)
    return loss


def scan_loss(model: DQNModel, scans: list[dict], cfg: DQNUpdateConfig) -> torch.Tensor | None:
    """Huber loss of the grasp Q-map against the rewards of scanned tries, one forward per scanned state.

    Each scan is {state, rotation, pixels (m, 2), rewards (m,), held (m,) bool}: the tries of one jaw
    angle, fitted together at network rotation ``rotation``; held and failed tries weigh alike (the
    mean over each group, added: a scan with both outcomes weighs about twice one with one), so the
    few grasps that hold are not averaged away. None when no scan has a try."""
    scans = [s for s in scans if len(s["rewards"])]
    if not scans:
        return None
    device = model.device
    states = torch.stack([_state_tensor(s["state"]) for s in scans]).to(device)
    rotations = torch.as_tensor([int(s["rotation"]) for s in scans], device=device)
    model.train()
    _, q_grasp = model(states, rotations=rotations)
    losses = []
    for b, s in enumerate(scans):
        px = torch.as_tensor(np.asarray(s["pixels"], np.int64), device=device)
        q = q_grasp[b, px[:, 0], px[:, 1]]
        per = F.huber_loss(q, torch.as_tensor(np.asarray(s["rewards"], np.float32), device=device),
                           reduction="none", delta=cfg.huber_delta)
        held = torch.as_tensor(np.asarray(s["held"], bool), device=device)
        groups = [per[mask].mean() for mask in (held, ~held) if bool(mask.any())]
        losses.append(torch.stack(groups).sum())
    return torch.stack(losses).mean()


def margin_loss(model: DQNModel, demos: list[dict], margin: float = 0.2, radius_px: int = 4) -> torch.Tensor:
    """DQfD's large-margin loss (Hester et al. 2018): max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E).

    l is ``margin`` everywhere except at the demonstrated primitive within ``radius_px`` of its pixel
    (any rotation): neighbouring pixels are the same motion to within the hand's size.
    """
    device = model.device
    states = torch.stack([_state_tensor(t["state"]) for t in demos]).to(device)
    model.train()
    q_push, q_grasp = model(states)                        # (B, K, H, W) each
    h, w = q_push.shape[-2:]
    rows = torch.arange(h, device=device)[:, None]
    cols = torch.arange(w, device=device)[None, :]
    losses = []
    for b, demo in enumerate(demos):
        grasp, r, i, j = (int(v) for v in demo["action"])
        near = ((rows - i) ** 2 + (cols - j) ** 2) <= radius_px ** 2
        pen_same = torch.where(near, 0.0, float(margin))[None]
        pen_other = torch.full((1, h, w), float(margin), device=device)
        same, other = (q_grasp[b], q_push[b]) if grasp else (q_push[b], q_grasp[b])
        best = torch.maximum((same + pen_same).amax(), (other + pen_other).amax())
        losses.append(best - same[r, i, j])
    return torch.stack(losses).mean()


def learning_step(model: DQNModel, target_model: DQNModel, optimizer: torch.optim.Optimizer, cfg: DQNUpdateConfig,
                  batch=None, weights=None, labels: list[dict] | None = None, demos: list[dict] | None = None,
                  label_weight: float = 1.0, margin_weight: float = 1.0, margin: float = 0.2,
                  margin_radius_px: int = 4, scans: list[dict] | None = None, scan_weight: float = 1.0) -> dict:
    """One gradient step on TD loss (replay batch) + label loss (tries) + margin loss (demonstrations)
    + scan loss (scanned states, see :func:`scan_loss`).

    Returns the floats of each term present ('loss' the TD loss, 'label_loss', 'margin_loss',
    'scan_loss') and the TD batch's 'td_errors' (for the replay's priorities)."""
    total = torch.zeros((), device=model.device)
    out: dict = {}
    if batch:
        td = td_loss(model, target_model, batch, cfg, weights)
        total = total + td["loss"]
        out.update(loss=float(td["loss"].detach()), td_errors=td["td_errors"], q=td["q"], target=td["target"])
    if labels:
        value = label_loss(model, labels, cfg)
        total = total + label_weight * value
        out["label_loss"] = float(value.detach())
    if demos:
        value = margin_loss(model, demos, margin, margin_radius_px)
        total = total + margin_weight * value
        out["margin_loss"] = float(value.detach())
    value = scan_loss(model, scans, cfg) if scans else None
    if value is not None:
        total = total + scan_weight * value
        out["scan_loss"] = float(value.detach())
    if not out:
        return out
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if cfg.grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
    optimizer.step()
    return out


def td_step(model: DQNModel, target_model: DQNModel, optimizer: torch.optim.Optimizer, batch: dict,
            cfg: DQNUpdateConfig, weights=None) -> dict:
    """One gradient step: {'loss': float, 'td_errors': (B,) y - Q, 'q': (B,), 'target': (B,)}.

    ``batch`` is a dict of tensors (see :func:`collate`) or the list of
    transitions :meth:`PrioritizedReplay.sample` gives. ``weights`` are the
    replay's importance weights (default 1); the loss is the weighted mean of
    Huber(Q(s, a) - y) over the batch.
    """
    return learning_step(model, target_model, optimizer, cfg, batch, weights)
