"""Episode-based TSN training: BCE on reference-segment scores plus batch-hard triplet loss; Adam."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.nn import functional as F

from iosg_cli.data.catalog import source_of
from iosg_cli.data.dataset import ObjectCrops, load_split, EmptySplitError
from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_json
from iosg_cli.models.tsn import TSN, TSNConfig, load_tsn, save_tsn
from iosg_cli.train.checkpoints import last_checkpoint, restore_optimizer, save_run_checkpoint
from iosg_cli.train.nway import run_episodes


@dataclass
class TSNTrainConfig:
    steps: int = 3000
    objects_per_episode: int = 16
    views_per_object: int = 4
    lr: float = 5e-4
    triplet_margin: float = 0.3
    val_every: int = 250
    checkpoint_every: int = 250
    val_episodes: int = 300
    ways: int = 5
    augment: bool = True
    colour_drop: float = 0.3        # share of episodes whose crops all lose their colour (grey, one hue, one colour)
    colour_neighbours: float = 0.6  # share of episodes of one object and the objects nearest it in colour
    leave_out: tuple = ()           # object sources (family names or prefixes) kept out of training
    seed: int = 0
    threads: int = 2


def _tensor(crops, mode: str) -> torch.Tensor:
    return torch.from_numpy(np.stack([c.channels(mode) for c in crops]))


def _augment(x: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Random 90-degree rotations and flips (the view changes), and brightness on the colour channels."""
    k = int(rng.integers(4))
    x = torch.rot90(x, k, dims=(2, 3))
    if rng.random() < 0.5:
        x = torch.flip(x, dims=(3,))
    gain = torch.from_numpy(rng.uniform(0.85, 1.15, (x.shape[0], 1, 1, 1)).astype(np.float32))
    x = x.clone()
    x[:, :3] = (x[:, :3] * gain).clamp(0, 1)
    return x


LUMA = torch.tensor([0.299, 0.587, 0.114])
TO_YIQ = torch.tensor([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
COLOUR_DROPS = ("grey", "hue", "uniform")


def drop_colour(views: torch.Tensor, refs: torch.Tensor, rng: np.random.Generator, kind: str | None = None):
    """The same colour change on every crop of an episode, so colour cannot tell its objects apart.

    One of: greyscale; a hue rotation (chroma turned in the YIQ plane by one random angle); one uniform
    colour times the luminance. Depth and mask channels are kept: the match has to come from shape and
    shading. A change shared by the reference and the candidates never makes colour contradict identity.
    """
    x = torch.cat([refs, views]).clone()
    rgb = x[:, :3]
    luma = (rgb * LUMA[None, :, None, None]).sum(1, keepdim=True)
    kind = kind or COLOUR_DROPS[int(rng.integers(len(COLOUR_DROPS)))]
    if kind == "grey":
        rgb = luma.expand_as(rgb)
    elif kind == "hue":
        a = float(rng.uniform(-np.pi, np.pi))
        turn = torch.tensor([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]], dtype=torch.float32)
        m = torch.linalg.inv(TO_YIQ) @ turn @ TO_YIQ
        rgb = torch.einsum("ij,njhw->nihw", m, rgb)
    else:
        colour = torch.from_numpy(rng.uniform(0.2, 1.0, 3).astype(np.float32))
        rgb = luma * (colour / colour.max() * 1.4)[None, :, None, None]
    x[:, :3] = rgb.clamp(0, 1)
    return x[len(refs):], x[: len(refs)]


def batch_hard_triplet(emb: torch.Tensor, labels: torch.Tensor, margin: float) -> torch.Tensor:
    dist = torch.cdist(emb, emb)
    same = labels[:, None] == labels[None, :]
    eye = torch.eye(len(labels), dtype=torch.bool)
    hardest_pos = (dist * (same & ~eye)).max(dim=1).values
    hardest_neg = dist.masked_fill(same, float("inf")).min(dim=1).values
    return F.relu(hardest_pos - hardest_neg + margin).mean()


def mean_colours(objects: list[ObjectCrops]) -> np.ndarray:
    """(N, 3) mean RGB (0-1) of each object's masked pixels over its reference crops."""
    out = np.zeros((len(objects), 3), np.float32)
    for k, obj in enumerate(objects):
        pixels = [c.rgb[c.mask.astype(bool)] for c in obj.refs]
        pixels = np.concatenate(pixels) if pixels else np.zeros((0, 3))
        out[k] = pixels.mean(axis=0) / 255.0 if len(pixels) else 0.5
    return out


def colour_neighbour_pick(colours: np.ndarray, size: int, rng: np.random.Generator, pool: int = 3) -> np.ndarray:
    """One random object and ``size - 1`` others drawn from the ``pool * size`` nearest it in mean colour.

    Hard negatives: objects of nearly one colour that only shape, texture or depth tell apart (a red
    triangle beside a red half-cylinder, a tennis ball beside a softball).
    """
    size = min(size, len(colours))
    anchor = int(rng.integers(len(colours)))
    dist = np.linalg.norm(colours - colours[anchor], axis=1)
    dist[anchor] = -1.0
    near = np.argsort(dist, kind="stable")[1: 1 + max(pool * size, size - 1)]
    return np.concatenate([[anchor], rng.choice(near, size=size - 1, replace=False)]).astype(int)


def episode(objects: list[ObjectCrops], cfg: TSNTrainConfig, rng: np.random.Generator, mode: str,
            colours: np.ndarray | None = None):
    """P objects x K views and one reference each; with ``colours``, the objects are colour neighbours."""
    size = min(cfg.objects_per_episode, len(objects))
    chosen = (rng.choice(len(objects), size=size, replace=False) if colours is None
              else colour_neighbour_pick(colours, size, rng))
    views, refs, labels = [], [], []
    for label, idx in enumerate(chosen):
        obj = objects[int(idx)]
        picks = rng.choice(len(obj.views), size=cfg.views_per_object, replace=len(obj.views) < cfg.views_per_object)
        views.extend(obj.views[int(p)] for p in picks)
        labels.extend([label] * cfg.views_per_object)
        refs.append(obj.refs[int(rng.integers(len(obj.refs)))])
    return _tensor(views, mode), _tensor(refs, mode), torch.tensor(labels)


def loss_terms(model: TSN, views, refs, labels, cfg: TSNTrainConfig, loss: str):
    emb = model.embed(torch.cat([refs, views]))
    e_ref, e_view = emb[: len(refs)], emb[len(refs):]
    terms = {}
    if loss in ("both", "bce"):
        logits = model.relate(e_ref[:, None, :], e_view[None, :, :])          # (P, P*K)
        target = (torch.arange(len(refs))[:, None] == labels[None, :]).float()
        pos_weight = torch.tensor(float(max(len(refs) - 1, 1)))
        terms["bce"] = F.binary_cross_entropy_with_logits(logits, target, pos_weight=pos_weight)
    if loss in ("both", "triplet"):
        all_labels = torch.cat([torch.arange(len(refs)), labels])
        terms["triplet"] = batch_hard_triplet(emb, all_labels, cfg.triplet_margin)
    return terms


@torch.no_grad()
def n_way_accuracy(model: TSN, objects: list[ObjectCrops], ways: int, episodes: int, seed: int,
                   source: str | None = None) -> dict:
    """N-way 1-shot: one reference, one view of its object and N-1 views of others, in random order.

    Scored by ``iosg_cli.train.nway.run_episodes``: ties split, NaN refused, 95 % interval by a
    bootstrap over target objects. ``source`` names the model in error messages.
    """
    if len(objects) < ways:
        raise IosgError(f"{ways}-way evaluation needs at least {ways} objects, the split has {len(objects)}",
                        source=source, fix="use fewer --ways or generate more objects")
    model.eval()
    mode = model.config.input_mode
    flat_views = [(k, v) for k, o in enumerate(objects) for v in range(len(o.views))]
    view_emb = torch.cat([model.embed(_tensor([objects[k].views[v] for k, v in flat_views[s:s + 512]], mode))
                          for s in range(0, len(flat_views), 512)])
    index = {kv: n for n, kv in enumerate(flat_views)}
    ref_emb = {k: model.reference_embeddings(_tensor(o.refs, mode)) for k, o in enumerate(objects)}   # (V, R, D)

    def score(target: int, cands: list, rng: np.random.Generator) -> np.ndarray:
        rows = [index[(k, int(rng.integers(len(objects[k].views))))] for k in cands]
        ref = ref_emb[target][:, int(rng.integers(len(objects[target].refs)))]
        return model.score_embeddings(ref, view_emb[rows]).numpy()

    result = run_episodes(score, len(objects), ways, episodes, seed, names=[o.id for o in objects], source=source)
    return result.to_dict()


RUN_FILE = "run.json"
OPTIONS = {"input_mode": "--input", "loss": "--loss", "arch": "--arch", "width": "--width", "lr": "--lr",
           "objects_per_episode": "--objects-per-episode", "colour_drop": "--colour-drop",
           "colour_neighbours": "--colour-neighbours", "leave_out": "--leave-out", "seed": "--seed"}
FREE = ("steps", "threads", "checkpoint_every", "val_every")   # a resumed run may change these: same weights


def _run_record(run_dir: Path) -> dict | None:
    """The run's run.json when ``iosg train-tsn`` wrote it; None when there is none or another program did."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise IosgError(f"the run's {RUN_FILE} is damaged ({exc})", source=str(path),
                        fix="restore it, or train into a new --run folder") from None
    if not isinstance(record, dict):
        return None
    made = record.get("command") == "train-tsn" or (isinstance(record.get("model"), dict)   # or by an earlier
                                                     and isinstance(record.get("train"), dict))  # version of it
    return record if made else None


def check_run_folder(run_dir: Path) -> None:
    """Refuse a run folder that is a file, or exists, is not empty and was not made by ``iosg train-tsn``."""
    from iosg_cli.run_lock import refuse_foreign_folder

    refuse_foreign_folder(run_dir, _run_record(run_dir) is not None, "--run", "the run folder is a file",
                          "the run folder exists and was not made by 'iosg train-tsn'",
                          "give a new or empty run folder (nothing in this one is changed)")


def _saved_train_config(last: Path) -> dict:
    """The training settings recorded in a checkpoint (runs from before colour-neighbour episodes: none)."""
    from iosg_cli.train.checkpoints import damaged, read_state

    saved = read_state(last / "trainer_state.json").get("train_config")
    if not isinstance(saved, dict):
        raise damaged(last / "trainer_state.json", "incomplete: it lacks the training settings (train_config)")
    saved.setdefault("colour_neighbours", 0.0)
    return saved


def _saved_model_config(last: Path) -> dict:
    """The model settings in a checkpoint's config.json (the weights are checked when the run loads them)."""
    from iosg_cli.train.checkpoints import read_state

    names = {f.name for f in fields(TSNConfig)}
    return {k: v for k, v in read_state(last / "config.json").items() if k in names}


def resumed_configs(run_dir: str | Path, model_options: dict, train_options: dict,
                    resume: bool = True) -> tuple[TSNConfig, TSNTrainConfig]:
    """The model and training settings of a run: the options given (None: not given), else (``resume``) what
    the run's last checkpoint was trained with, else the defaults. A given ``checkpoint_every`` also sets
    ``val_every``."""
    model, train = {}, {}
    run_dir = Path(run_dir)
    last = last_checkpoint(run_dir) if resume and run_dir.is_dir() and _run_record(run_dir) is not None else None
    if last is not None:
        model, train = _saved_model_config(last), _saved_train_config(last)
    given = {k: v for k, v in train_options.items() if v is not None}
    if "checkpoint_every" in given:
        given["val_every"] = given["checkpoint_every"]
    names = {f.name for f in fields(TSNTrainConfig)}
    train = {k: v for k, v in {**train, **given}.items() if k in names}
    train["leave_out"] = tuple(train.get("leave_out", ()))
    model_config = config_from_options(**{**model, **{k: v for k, v in model_options.items() if v is not None}})
    return model_config, TSNTrainConfig(**train)


def _option_text(name: str, value) -> str:
    if name == "leave_out":
        return " ".join(f"--leave-out {v}" for v in value) or "no --leave-out"
    return f"{OPTIONS[name]} {value}" if name in OPTIONS else f"{name} = {value!r}"


def _refuse_changes(saved: dict, given: dict, source: Path) -> None:
    """A resumed run continues with the settings it was started with: another value is refused, named."""
    for name, old in saved.items():
        new = given.get(name, old)
        if name in FREE or name == "type" or _same(old, new):
            continue
        option = OPTIONS.get(name, name)
        keep = (f"resume with {_option_text(name, old)} (or leave {option} out: a resumed run keeps its own)"
                if old or name != "leave_out" else "resume without --leave-out")
        raise IosgError(f"this run was started with {_option_text(name, old)}, not {_option_text(name, new)}",
                        source=str(source), field=name, fix=f"{keep}, or train into a new --run folder")


def _same(old, new) -> bool:
    """Equal settings (a list read back from JSON equals the tuple it was written from)."""
    if isinstance(old, list):
        old = tuple(old)
    if isinstance(new, list):
        new = tuple(new)
    return old == new


def check_run(run_dir: Path, model_config: TSNConfig, cfg: TSNTrainConfig, resume: bool) -> Path | None:
    """Check the run folder (``check_run_folder``) and, resuming, the settings; the checkpoint to resume from."""
    check_run_folder(run_dir)
    last = last_checkpoint(run_dir) if resume else None
    if last is not None:
        _refuse_changes(_saved_model_config(last), model_config.to_dict(), last / "config.json")
        _refuse_changes(_saved_train_config(last), asdict(cfg), last / "trainer_state.json")
    return last


def data_fingerprint(data_dir: str | Path, train: list) -> str:
    """What a run learns from: the dataset's rendering settings and its training objects (not the folder's path,
    so a moved dataset still resumes)."""
    import hashlib

    from iosg_cli.data.dataset import load_index

    recipe = load_index(data_dir).get("config")
    text = json.dumps({"config": recipe, "train": sorted(o.id for o in train)}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def check_same_data(run_dir: Path, data_dir: str | Path, fingerprint: str) -> None:
    """A resumed run trains on the data it started with: another dataset is refused, naming both."""
    record = _run_record(run_dir) or {}
    old = record.get("data_fingerprint")
    if old is None or old == fingerprint:        # runs from before the fingerprint: not checked
        return
    raise IosgError(f"this run was trained on --data {record.get('data')}; --data {data_dir} holds other objects "
                    "or other rendering settings", source=str(run_dir / RUN_FILE), field="data",
                    fix=f"resume with --data {record.get('data')}, or train into a new --run folder")


def check_fresh(run_dir: Path) -> None:
    """--fresh never mixes a new run's checkpoints with an old one's (pruning would keep the old, higher steps)."""
    last = last_checkpoint(run_dir) if run_dir.is_dir() else None
    if last is not None:
        raise IosgError(f"--fresh: the run folder already holds checkpoints (last: {last.name}); a new run would "
                        "mix its checkpoints with them", source=str(run_dir), field="--fresh",
                        fix="give a new --run folder, or leave --fresh out to resume this run")


def _splits(data_dir: str | Path, cfg: TSNTrainConfig) -> tuple[list, list]:
    """The training and validation objects (without the left-out sources)."""
    train = load_split(data_dir, "train")
    try:
        val = load_split(data_dir, "val")
    except EmptySplitError:
        val = []                   # no validation split: train without validation (a damaged one is an error)
    if cfg.leave_out:
        train = [o for o in train if not source_of(o.family, cfg.leave_out)]
        val = [o for o in val if not source_of(o.family, cfg.leave_out)]
        if len(train) < 2:
            raise IosgError(f"leaving out {', '.join(cfg.leave_out)} leaves {len(train)} training object(s)",
                            source=str(data_dir), fix="leave out fewer sources")
    return train, val


def train_tsn(data_dir: str | Path, run_dir: str | Path, model_config: TSNConfig, cfg: TSNTrainConfig,
              progress: Callable[[int, dict], None] | None = None, resume: bool = True) -> dict:
    """Train (or resume) a TSN; checkpoints every ``checkpoint_every`` steps, RUN/training_curve.png at the end;
    returns the history.

    The run folder is locked for the run (``run_lock``). A folder ``iosg train-tsn`` did not make, and a
    resumed run given other settings (``FREE`` ones apart), are refused before anything is written
    (``check_run``).
    """
    from iosg_cli.run_lock import folder_lock
    from iosg_cli.train.plots import training_curve

    run_dir = Path(run_dir)
    cfg = TSNTrainConfig(**{**asdict(cfg), "leave_out": tuple(cfg.leave_out)})
    check_run(run_dir, model_config, cfg, resume)
    if not resume:
        check_fresh(run_dir)
    torch.set_num_threads(cfg.threads)
    train, val = _splits(data_dir, cfg)
    fingerprint = data_fingerprint(data_dir, train)
    check_same_data(run_dir, data_dir, fingerprint)
    with folder_lock(run_dir, "train-tsn"):
        last = check_run(run_dir, model_config, cfg, resume)      # again, holding the folder
        result = _train(data_dir, run_dir, model_config, cfg, train, val, last, progress, fingerprint)
        training_curve(result["history"], run_dir / "training_curve.png")
    return result


def _restore(last: Path, optimizer, rng: np.random.Generator) -> tuple[int, list]:
    """Optimiser and RNG state of a checkpoint; its step and history."""
    from iosg_cli.train.checkpoints import damaged

    state = restore_optimizer(last, optimizer)
    try:
        step, history = int(state["step"]), list(state["history"])
        rng.bit_generator.state = state["numpy_rng"]
    except KeyError as exc:
        raise damaged(last / "trainer_state.json", f"incomplete: it lacks {exc}") from None
    except (TypeError, ValueError) as exc:
        raise damaged(last / "trainer_state.json", f"damaged ({type(exc).__name__}: {exc})") from None
    return step, history


def _train(data_dir, run_dir: Path, model_config: TSNConfig, cfg: TSNTrainConfig, train: list, val: list,
           last: Path | None, progress, fingerprint: str | None = None) -> dict:
    if last is not None:
        model = load_tsn(last)
    else:
        torch.manual_seed(cfg.seed)
        model = TSN(**model_config.to_dict())
    model_config = model.config
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    rng = np.random.default_rng(cfg.seed)
    step, history = 0, []
    if last is not None:
        step, history = _restore(last, optimizer, rng)
    atomic_write_json(run_dir / RUN_FILE, {"command": "train-tsn", "model": model_config.to_dict(),
                                           "train": asdict(cfg), "data": str(data_dir),
                                           "data_fingerprint": fingerprint})
    colours = mean_colours(train) if cfg.colour_neighbours > 0 else None
    t0 = time.perf_counter()
    while step < cfg.steps:
        model.train()
        hard = cfg.colour_neighbours > 0 and rng.random() < cfg.colour_neighbours
        views, refs, labels = episode(train, cfg, rng, model_config.input_mode, colours if hard else None)
        if cfg.augment:
            if cfg.colour_drop > 0 and rng.random() < cfg.colour_drop:
                views, refs = drop_colour(views, refs, rng)
            views, refs = _augment(views, rng), _augment(refs, rng)
        terms = loss_terms(model, views, refs, labels, cfg, model_config.loss)
        loss = sum(terms.values())
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        step += 1
        record = {"step": step, "loss": loss.item(), **{k: v.item() for k, v in terms.items()}}
        if (step % cfg.val_every == 0 or step == cfg.steps) and len(val) >= 2:
            ways = min(cfg.ways, len(val))      # tiny datasets: as many ways as there are objects
            record["val"] = n_way_accuracy(model, val, ways, cfg.val_episodes, seed=1234,
                                           source=f"{run_dir} (validation at step {step})")["accuracy"]
        history.append(record)
        if progress:
            progress(step, record)
        if step % cfg.checkpoint_every == 0 or step == cfg.steps:
            save_run_checkpoint(run_dir, step, lambda folder: save_tsn(model, folder), optimizer,
                                {"step": step, "history": history, "numpy_rng": rng.bit_generator.state,
                                 "train_config": asdict(cfg), "seconds": time.perf_counter() - t0})
    return {"steps": step, "history": history}


def config_from_options(**options) -> TSNConfig:
    names = {f.name for f in fields(TSNConfig)}
    return TSNConfig(**{k: v for k, v in options.items() if k in names}).validate()
