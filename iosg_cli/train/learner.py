"""The learning half of ``iosg train-dqn``: the DQN, its target network, replay, labels and losses.

Per motion the learner takes what a collector made (``collector.StepData``): the transition into
the prioritised replay, the labelled tries and demonstrations into the label store. Each update is
one gradient step on the sum of

* the TD loss on a replay batch (Huber; y = r + gamma max Q_target(s') only where the motion
  changed the scene, else y = r: a failure never borrows the value of the scene it failed in),
* the label loss on a batch of tries with balanced outcomes (Huber to the reward), each sample
  rotated in 360/K-degree steps with r shifted to match and shifted by a few pixels,
* DQfD's large-margin loss on demonstrations (the oracle's executed motions), when there are any,
* the scan loss on scanned states (a lattice of grasps over the target, fitted a jaw angle at a time).

``save`` / ``restore`` cover the weights, the optimiser, the replay and the label store.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.train.dqn_config import DQNTrainConfig, StageConfig


class Learner:
    def __init__(self, config: DQNTrainConfig, device: str = "cpu"):
        from iosg_cli.models.dqn import DQNModel
        from iosg_cli.train.dqn_update import DQNUpdateConfig, make_optimizer
        from iosg_cli.train.labels import LabelStore
        from iosg_cli.train.replay import PrioritizedReplay

        self.config = config
        self.device = device
        self.model = DQNModel(**config.dqn).to(device)
        self.target = DQNModel(**config.dqn).to(device)
        self.target.load_state_dict(self.model.state_dict())
        self.update_cfg = DQNUpdateConfig(gamma=config.gamma, lr=config.lr, batch_size=config.batch_size,
                                          target_sync=config.target_sync, grasp_symmetry=config.grasp_symmetry,
                                          double_dqn=config.double_dqn, stored_future=config.stored_future)
        self.optimizer = make_optimizer(self.model, self.update_cfg)
        self.replay = PrioritizedReplay(config.replay_capacity, alpha=config.replay_alpha)
        self.labels = LabelStore(config.labels.state_capacity, config.labels.item_capacity)
        self.updates = 0

    # ------------------------------------------------------------ taking experience in
    def take(self, data) -> None:
        """A motion's transitions into the replay (in order) and its labelled tries into the label store."""
        if data.staged is not None:              # sent by an actor to the replay actor: taken in, in order
            self.replay.commit(data.staged)
        for transition, priority in data.transitions:
            self.replay.add(transition, priority)
        if data.labelled is not None:
            state, items = data.labelled
            serial = self.labels.add_state(state)
            for action, reward, held, source in items:
                self.labels.add(serial, action, reward, held, source)
            if data.demo is not None:
                self.labels.add(serial, data.demo, 0.0, False, "demo")

    # ------------------------------------------------------------ learning
    def _augmented(self, items: list[dict], rng: np.random.Generator) -> list[dict]:
        from iosg_cli.train.augment import augment

        lab = self.config.labels
        K = self.model.config.num_rotations
        out = []
        for item in items:
            state, action = augment(item["state"], item["action"], rng, K, lab.rotations, lab.shift_px)
            out.append({**item, "state": state, "action": action})
        return out

    def _scan_batch(self, rng: np.random.Generator) -> list[dict] | None:
        """``labels.scan_batch`` scanned states, each augmented and cut to the tries of one jaw angle: the
        network rotation is drawn, and a try at r counts at r and at r + K/2 (parallel jaws)."""
        from iosg_cli.train.augment import augment_scan

        lab = self.config.labels
        K = self.model.config.num_rotations
        out = []
        for scan in self.labels.sample_scans(lab.scan_batch, rng):
            scan = augment_scan(scan, rng, K, lab.rotations, lab.shift_px)
            rotation = int(rng.integers(K))
            r = scan["actions"][:, 1]
            same = (r % (K // 2) == rotation % (K // 2)) if self.config.grasp_symmetry else (r == rotation)
            out.append({"state": scan["state"], "rotation": rotation, "pixels": scan["actions"][same][:, 2:4],
                        "rewards": scan["rewards"][same], "held": scan["held"][same]})
        return out or None

    def learn(self, stage: StageConfig, rng: np.random.Generator, iteration: int) -> dict:
        """The stage's updates for one motion; the mean of each loss term (NaN where none was made)."""
        from iosg_cli.train.dqn_update import learning_step

        lab = self.config.labels
        terms: dict[str, list[float]] = {"loss": [], "label_loss": [], "margin_loss": [], "scan_loss": []}
        for _ in range(stage.updates if stage.learn_dqn else 0):
            idx = batch = weights = None
            if len(self.replay) >= self.config.batch_size:
                idx, batch, weights = self.replay.sample(self.config.batch_size, rng, beta=self.update_cfg.per_beta)
            labels = demos = None
            if lab.weight > 0 and len(self.labels):
                labels = self._augmented(self.labels.sample(lab.batch_size, rng, lab.balance), rng) or None
            if lab.margin_weight > 0:
                demos = self._augmented(self.labels.sample_demos(lab.demo_batch, rng), rng) or None
            scans = self._scan_batch(rng) if lab.scan_weight > 0 and lab.scan_batch > 0 else None
            if batch is None and labels is None and demos is None and scans is None:
                break
            out = learning_step(self.model, self.target, self.optimizer, self.update_cfg, batch, weights, labels,
                                demos, lab.weight, lab.margin_weight, lab.margin, lab.margin_radius_px,
                                scans, lab.scan_weight)
            values = [out[k] for k in terms if k in out]
            if not np.isfinite(values).all() or ("td_errors" in out and not np.isfinite(out["td_errors"]).all()):
                raise IosgError(f"the learning loss is not finite at iteration {iteration}", source="train-dqn",
                                fix="lower lr in the training config, or resume from an earlier checkpoint")
            for k in terms:
                if k in out:
                    terms[k].append(out[k])
            if idx is not None:
                self.replay.update_priorities(idx, out["td_errors"])
            self.updates += 1
        return {k: (float(np.mean(v)) if v else float("nan")) for k, v in terms.items()}

    def sync(self) -> None:
        from iosg_cli.train.dqn_update import sync_target

        sync_target(self.model, self.target)

    # ------------------------------------------------------------ checkpoints
    def save(self, folder: Path) -> None:
        """dqn/, target_dqn.safetensors, replay.npz and labels.npz (the optimiser goes with the run state)."""
        from safetensors.torch import save_file

        from iosg_cli.models.dqn import save_dqn

        save_dqn(self.model, folder / "dqn")
        save_file({k: v.contiguous() for k, v in self.target.state_dict().items()},
                  str(folder / "target_dqn.safetensors"))
        self.replay.save(folder / "replay.npz")
        self.labels.save(folder / "labels.npz")

    def restore(self, folder: Path) -> None:
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.dqn import DQNModel
        from iosg_cli.train.checkpoints import damaged, read_tensors
        from iosg_cli.train.labels import LabelStore
        from iosg_cli.train.replay import PrioritizedReplay

        try:
            self.model.load_state_dict(load_checkpoint(folder / "dqn", "iosg-dqn", DQNModel).state_dict())
        except RuntimeError as exc:
            raise damaged(folder / "dqn" / "config.json", f"not the DQN of this run's training config "
                                                         f"({str(exc).splitlines()[0]})") from None
        path = folder / "target_dqn.safetensors"
        try:
            self.target.load_state_dict(read_tensors(path))
        except RuntimeError as exc:
            raise damaged(path, f"not weights of this model ({str(exc).splitlines()[0]})") from None
        from iosg_cli.train.compact import is_compact

        if is_compact(folder):                   # a compact copy: buffers start empty (train.compact)
            return
        self.replay = PrioritizedReplay.load(folder / "replay.npz")
        self.labels = LabelStore.load(folder / "labels.npz")
