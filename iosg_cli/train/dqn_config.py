"""The training configuration of ``iosg train-dqn``: the paper's stages 1-3 as a YAML file.

Every count is configurable; the shipped default (``default_config_file()``) is sized to
finish on 2 CPU cores within the budget stated in the README. Unknown keys and bad values
are refused with the file, the field and a fix.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from iosg_cli.errors import IosgError

STAGE_KINDS = ("greedy", "grasp-only", "coordinator", "oracle")


@dataclass
class StageConfig:
    """One stage: how actions are chosen, on which training scene, for how many iterations (motions)."""

    name: str
    kind: str = "greedy"            # greedy: max(Q_g) vs max(Q_p) (VPG); grasp-only; coordinator: p_c >= tau;
                                    # oracle: the heuristic oracle acts (a warm start from its demonstrations)
    iterations: int = 500
    scene: str | list = "stage1-3-obstacles"   # training scene: shipped name (scenes/training/) or a YAML file;
                                    # a list: episode e plays scene e mod len(list) (a mix of layouts)
    epsilon_start: float = 0.5      # chance of a random primitive, decayed linearly over the stage
    epsilon_end: float = 0.1
    random_location: float = 0.2    # chance (times epsilon/epsilon_start) of a random pixel on an object
    target_location: float = 0.0    # chance (times epsilon/epsilon_start) of a random pixel where S says target
    train_coordinator: bool = False  # update f_a and the GTI classifier during this stage
    learn_dqn: bool = True
    updates: int = 1                # TD updates (batches from the replay) per iteration
    labels: bool = True             # dense labels: tries simulated and undone at each state (LabelConfig)
    scan: bool = True               # scans too, on labels.scan_fraction of the states (off where the targets
                                    # lie alone: nearly every grasp holds, and each try lifts the whole way)
    oracle_tries: int = 0           # DAgger: the heuristic oracle's grasp candidates tried on the learner's states
                                    # too (privileged labels: a warm-started run's, never a from-scratch one's)


@dataclass
class LabelConfig:
    """Dense labels (``tasks.tries``): at each training state, motions tried in the simulator and undone.

    Each try is a labelled sample of its head (its learning target is its reward: a try has no future
    value), fitted with a Huber loss beside the TD loss, in batches that balance the outcomes, each
    sample turned by a random multiple of 360/K degrees and shifted by up to ``shift_px``.

    A scan (``scan_fraction`` of the states) tries every grasp on a lattice over the visible target (the
    simulator's mask: the labels come from the simulator anyway) and its rim: hundreds of labels of one state, which show where on the target the jaws hold and where
    they slip. Each update fits ``scan_batch`` scanned states at one network rotation each, over all
    their labelled pixels of that jaw angle, with held and failed tries weighted alike.
    """

    best_grasps: int = 3            # the model's best distinct grasps (hard negatives once it is wrong)
    target_grasps: int = 2          # random grasps where S sees the target
    object_grasps: int = 1          # random grasps on other objects
    pushes: int = 1                 # the model's best distinct pushes (each settles and renders: dearer)
    min_distance_px: int = 6        # distinct tries lie at least this far apart
    batch_size: int = 8             # labelled tries per update
    weight: float = 1.0             # of the label loss beside the TD loss
    balance: bool = True            # each outcome group (grasp held / failed, push rewarded / not) equally likely
    rotations: bool = True          # augment by rotating heightmaps and r together
    shift_px: int = 4               # augment by shifting up to this many pixels
    state_capacity: int = 2500      # labelled states kept (about 0.3 MB each)
    item_capacity: int = 200000     # labelled tries kept (46 bytes each; a scanned state holds hundreds)
    scan_fraction: float = 0.0      # share of training states whose target is scanned (0: none)
    scan_stride_px: int = 4         # a scan tries every grasp on a lattice of this pitch over the target ...
    scan_margin_px: int = 3         # ... the visible target mask grown by this ...
    scan_rotations: int = 0         # ... at this many rotations per pixel (0: all K/2 distinct jaw angles)
    scan_batch: int = 2             # scanned states per update, each fitted at one rotation over all its pixels
    scan_weight: float = 1.0        # of the scan loss beside the TD loss
    margin: float = 0.2             # DQfD large-margin loss on the oracle's executed motions (oracle stages)
    margin_weight: float = 1.0
    margin_radius_px: int = 4       # pixels around the demonstrated one that count as the same motion
    demo_batch: int = 1             # demonstrations per update (each a forward over all K rotations)


@dataclass
class CoordinatorTrainConfig:
    lr: float = 1e-3
    batch_size: int = 32
    update_every: int = 10          # iterations between coordinator updates
    steps_per_update: int = 4
    min_samples: int = 32           # no update before this many recorded grasps
    tau: float = 0.5                # threshold used while acting in stage 3 (ROC picks the final one)


@dataclass
class ValidationConfig:
    """``iosg eval-qmaps`` at checkpoints, on validation scenes of the run's own (never evaluation scenes):
    training-scene names or YAML files, with seeds apart from the run's."""

    scenes: list = field(default_factory=lambda: ["coordination-packed", "stage1-8-obstacles"])
    trials: int = 6                 # states per scene
    tries: int = 4                  # the model's best distinct grasps tried per state
    oracle_tries: int = 4           # the oracle's candidates tried too (which states some grasp can solve)
    seed: int = 104729
    every: int = 1                  # at every N-th checkpoint (0: never)


@dataclass
class DQNTrainConfig:
    stages: list[StageConfig] = field(default_factory=list)
    dqn: dict = field(default_factory=dict)              # DQNConfig overrides (trunk, width, ...)
    gamma: float = 0.5
    lr: float = 5e-4
    batch_size: int = 4
    target_sync: int = 50           # iterations between target-network copies
    replay_capacity: int = 1500
    replay_alpha: float = 0.6
    grasp_symmetry: bool = False    # also fit each grasp at rotation r + K/2 (VPG's symmetric grasps)
    double_dqn: bool = False        # future value: the target network at the online network's best action
    stored_future: bool = False     # future value computed once per transition when recorded (VPG), not per update
    episode_motions: int = 10       # a training episode ends after this many motions (or the target grasped)
    checkpoint_every: int = 250     # a checkpoint at the first episode end after this many iterations
    keep_checkpoints: int = 2
    similarity: str = "tsn"         # S during training: a similarity backend (tsn, oracle, color-hist, ...)
    segmenter: str = "depth"
    similarity_model: str | None = None
    coordinator: CoordinatorTrainConfig = field(default_factory=CoordinatorTrainConfig)
    change_pixels: int = 300        # VPG's change test: a motion that changed the depth heightmap by > 1 cm in
                                    # fewer pixels (and held nothing) gets no future value: y = r
    labels: LabelConfig = field(default_factory=LabelConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    tensorboard: bool | None = None  # TensorBoard events in RUN/tensorboard (None: when tensorboard is installed)

    @property
    def total_iterations(self) -> int:
        return sum(s.iterations for s in self.stages)

    def to_dict(self) -> dict:
        return asdict(self)


def default_config_file() -> Path:
    return Path(__file__).with_name("dqn_default.yaml")


def _check_keys(raw: dict, cls, source: str, where: str) -> None:
    known = {f.name for f in fields(cls)}
    for key in raw:
        if key not in known:
            raise IosgError(f"unknown key {key!r}", source=source, field=f"{where}{key}",
                            fix=f"use one of: {', '.join(sorted(known))}")


def _typed(cls, raw: dict, source: str, where: str):
    _check_keys(raw, cls, source, where)
    values = {}
    for f in fields(cls):
        if f.name not in raw:
            continue
        value = raw[f.name]
        default = getattr(cls, f.name, None) if not callable(getattr(cls, f.name, None)) else None
        kind = type(default) if default is not None else None
        if kind is bool and not isinstance(value, bool):
            raise IosgError(f"{f.name} must be true or false, not {value!r}", source=source, field=where + f.name,
                            fix="write true or false")
        if kind in (int, float) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise IosgError(f"{f.name} must be a number, not {value!r}", source=source, field=where + f.name,
                            fix="write a number")
        if kind is int and float(value) != int(value):
            raise IosgError(f"{f.name} must be a whole number, not {value!r}", source=source, field=where + f.name,
                            fix="write a whole number")
        values[f.name] = kind(value) if kind in (int, float) else value
    return values


def config_from_dict(raw: dict, source: str = "training config") -> DQNTrainConfig:
    """Validate a parsed YAML mapping into a DQNTrainConfig."""
    if not isinstance(raw, dict):
        raise IosgError("the training config must be a mapping", source=source, fix="see the shipped dqn_default.yaml")
    raw = dict(raw)
    stages_raw = raw.pop("stages", None)
    coord_raw = raw.pop("coordinator", {}) or {}
    labels_raw = raw.pop("labels", {}) or {}
    validation_raw = raw.pop("validation", {}) or {}
    tensorboard = raw.pop("tensorboard", None)
    if tensorboard is not None and not isinstance(tensorboard, bool):
        raise IosgError(f"tensorboard must be true or false, not {tensorboard!r}", source=source, field="tensorboard",
                        fix="write true, false, or leave it out (on when tensorboard is installed)")
    values = _typed(DQNTrainConfig, raw, source, "")
    if not isinstance(stages_raw, list) or not stages_raw:
        raise IosgError("no stages given", source=source, field="stages", fix="list at least one stage")
    stages = []
    for k, st in enumerate(stages_raw):
        where = f"stages[{k}]."
        if not isinstance(st, dict) or "name" not in st:
            raise IosgError("each stage must be a mapping with a name", source=source, field=f"stages[{k}]",
                            fix="write '- name: ...' and the stage's keys")
        stage = StageConfig(**_typed(StageConfig, st, source, where))
        if not (isinstance(stage.scene, str) or (isinstance(stage.scene, list) and stage.scene
                                                 and all(isinstance(v, str) for v in stage.scene))):
            raise IosgError("scene must be a scene name, a YAML file, or a list of them", source=source,
                            field=where + "scene", fix="e.g. 'scene: stage1-8-obstacles' or "
                                                      "'scene: [stage1-8-obstacles, coordination-packed]'")
        if stage.kind not in STAGE_KINDS:
            raise IosgError(f"unknown stage kind {stage.kind!r}", source=source, field=where + "kind",
                            fix=f"use one of: {', '.join(STAGE_KINDS)}")
        for name in ("iterations", "updates"):
            if getattr(stage, name) < 1:
                raise IosgError(f"{name} must be at least 1", source=source, field=where + name,
                                fix="give a positive count")
        for name in ("epsilon_start", "epsilon_end", "random_location", "target_location"):
            if not 0.0 <= getattr(stage, name) <= 1.0:
                raise IosgError(f"{name} must lie in [0, 1]", source=source, field=where + name, fix="give a probability")
        stages.append(stage)
    if not isinstance(coord_raw, dict):
        raise IosgError("coordinator must be a mapping", source=source, field="coordinator", fix="see dqn_default.yaml")
    coordinator = CoordinatorTrainConfig(**_typed(CoordinatorTrainConfig, coord_raw, source, "coordinator."))
    if not isinstance(labels_raw, dict):
        raise IosgError("labels must be a mapping", source=source, field="labels", fix="see dqn_default.yaml")
    labels = LabelConfig(**_typed(LabelConfig, labels_raw, source, "labels."))
    if not isinstance(validation_raw, dict):
        raise IosgError("validation must be a mapping", source=source, field="validation", fix="see dqn_default.yaml")
    validation = ValidationConfig(**_typed(ValidationConfig, validation_raw, source, "validation."))
    if not isinstance(validation.scenes, list) or not all(isinstance(v, str) for v in validation.scenes):
        raise IosgError("validation.scenes must be a list of scene names or YAML files", source=source,
                        field="validation.scenes", fix="e.g. 'scenes: [coordination-packed]'")
    cfg = DQNTrainConfig(stages=stages, coordinator=coordinator, labels=labels, validation=validation,
                         tensorboard=tensorboard, **values)
    for name in ("batch_size", "target_sync", "replay_capacity", "episode_motions", "checkpoint_every",
                 "keep_checkpoints"):
        if getattr(cfg, name) < 1:
            raise IosgError(f"{name} must be at least 1", source=source, field=name, fix="give a positive count")
    if not isinstance(cfg.dqn, dict):
        raise IosgError("dqn must be a mapping of DQN settings", source=source, field="dqn", fix="e.g. 'dqn: {trunk: fcn}'")
    _check_ranges(cfg, source)
    return cfg


def _check_ranges(cfg: DQNTrainConfig, source: str) -> None:
    def bad(name: str, why: str, fix: str):
        raise IosgError(f"{name} {why}", source=source, field=name, fix=fix)

    if not 0.0 <= cfg.gamma < 1.0:
        bad("gamma", f"must lie in [0, 1), not {cfg.gamma}", "use 0.5 (VPG, GTI)")
    if not cfg.lr > 0:
        bad("lr", f"must be positive, not {cfg.lr}", "use 0.0005")
    if not cfg.replay_alpha >= 0:
        bad("replay_alpha", f"must not be negative, not {cfg.replay_alpha}", "use 0.6")
    c = cfg.coordinator
    if not c.lr > 0:
        bad("coordinator.lr", f"must be positive, not {c.lr}", "use 0.001")
    for name, low in (("batch_size", 2), ("update_every", 1), ("steps_per_update", 1), ("min_samples", 2)):
        if getattr(c, name) < low:
            bad(f"coordinator.{name}", f"must be at least {low}", f"give {low} or more")
    if not 0.0 <= c.tau <= 1.0:
        bad("coordinator.tau", f"must lie in [0, 1], not {c.tau}", "use 0.5")
    if cfg.change_pixels < 0:
        bad("change_pixels", f"must not be negative, not {cfg.change_pixels}", "use 300 (VPG)")
    lab = cfg.labels
    for name in ("best_grasps", "target_grasps", "object_grasps", "pushes", "min_distance_px", "shift_px",
                 "margin_radius_px", "scan_margin_px", "scan_rotations", "scan_batch"):
        if getattr(lab, name) < 0:
            bad(f"labels.{name}", "must not be negative", "give 0 or more")
    for name in ("batch_size", "state_capacity", "item_capacity", "demo_batch"):
        if getattr(lab, name) < 1:
            bad(f"labels.{name}", "must be at least 1", "give a positive count")
    for name in ("weight", "margin", "margin_weight", "scan_weight"):
        if not getattr(lab, name) >= 0:
            bad(f"labels.{name}", "must not be negative", "give 0 or more")
    if not 0.0 <= lab.scan_fraction <= 1.0:
        bad("labels.scan_fraction", f"must lie in [0, 1], not {lab.scan_fraction}", "use 0 (no scans) to 1 (every state)")
    if lab.scan_stride_px < 1:
        bad("labels.scan_stride_px", "must be at least 1", "use 4")
    v = cfg.validation
    for name in ("trials", "tries"):
        if getattr(v, name) < 1:
            bad(f"validation.{name}", "must be at least 1", "give a positive count")
    for name in ("oracle_tries", "every"):
        if getattr(v, name) < 0:
            bad(f"validation.{name}", "must not be negative", "give 0 or more")
    for k, stage in enumerate(cfg.stages):
        if stage.oracle_tries < 0:
            bad(f"stages[{k}].oracle_tries", "must not be negative", "give 0 or more")


def check_config(cfg: DQNTrainConfig, source: str = "training config", base: Path | None = None) -> None:
    """What a config names must exist: the DQN settings, the perception backends, every stage's scene."""
    from iosg_cli.models.dqn import DQNConfig
    from iosg_cli.perception import SEGMENTERS, SIMILARITY

    known = {f.name for f in fields(DQNConfig)} - {"type"}
    for key in cfg.dqn:
        if key not in known:
            raise IosgError(f"unknown DQN setting {key!r}", source=source, field=f"dqn.{key}",
                            fix=f"use one of: {', '.join(sorted(known))}")
    try:
        DQNConfig(**cfg.dqn).validate()
    except (TypeError, ValueError) as exc:
        raise IosgError(f"bad DQN settings: {exc}", source=source, field="dqn", fix="correct that value in the dqn: section (the shipped dqn_default.yaml shows valid settings)") from None
    for field_name, registry, name in (("similarity", SIMILARITY, cfg.similarity), ("segmenter", SEGMENTERS,
                                                                                    cfg.segmenter)):
        try:
            registry.get(name)
        except IosgError as exc:
            raise IosgError(exc.message, source=source, field=field_name,
                            fix=exc.fix or f"use one of: {', '.join(registry.names())}") from None
    for k, stage in enumerate(cfg.stages):
        for name in stage_scenes(stage):
            training_scene_file(name, base, source, f"stages[{k}].scene")
    for k, name in enumerate(cfg.validation.scenes):
        training_scene_file(name, base, source, f"validation.scenes[{k}]")


def stage_scenes(stage: StageConfig) -> list[str]:
    """The stage's training scenes (one, or the list it mixes)."""
    return [stage.scene] if isinstance(stage.scene, str) else list(stage.scene)


def episode_scene(stage: StageConfig, episode: int) -> Path:
    """The training scene episode ``episode`` plays: the stage's scenes in turn."""
    names = stage_scenes(stage)
    return training_scene_file(names[episode % len(names)])


def training_scene_file(name: str, base: Path | None = None, source: str = "training config",
                        field_name: str = "stages[].scene") -> Path:
    """A stage's scene: a YAML path (relative to the config file's folder) or a name in scenes/training/."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml"):
        path = path if path.is_absolute() or base is None else base / path
        if not path.is_file():
            raise IosgError(f"training scene {name!r} not found", source=source, field=field_name,
                            fix="give an existing scene YAML file")
        return path
    from iosg_cli.scene.shipped import shipped_root

    candidate = shipped_root() / "training" / f"{name}.yaml"
    if not candidate.is_file():
        names = sorted(p.stem for p in (shipped_root() / "training").glob("*.yaml"))
        raise IosgError(f"unknown training scene {name!r}", source=source, field=field_name,
                        fix=f"name one of {', '.join(names)} or give a YAML file")
    return candidate


def load_config(path: str | Path | None = None) -> DQNTrainConfig:
    """Read a training config YAML (the shipped default when ``path`` is None)."""
    import yaml

    file = Path(path) if path else default_config_file()
    if not file.is_file():
        raise IosgError("training config not found", source=str(file), fix="give an existing YAML file")
    try:
        raw = yaml.safe_load(file.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise IosgError(f"not valid YAML ({str(exc).splitlines()[0]})", source=str(file),
                        fix="fix the YAML syntax") from None
    cfg = config_from_dict(raw, str(file))
    check_config(cfg, str(file), file.parent)
    def absolute(name: str) -> str:                 # scene files relative to the config file, recorded absolute
        if Path(name).suffix in (".yaml", ".yml"):
            return str(training_scene_file(name, file.parent.resolve(), str(file)).resolve())
        return name

    for stage in cfg.stages:
        stage.scene = absolute(stage.scene) if isinstance(stage.scene, str) else [absolute(n) for n in stage.scene]
    for k, name in enumerate(cfg.validation.scenes):
        if Path(name).suffix in (".yaml", ".yml"):
            cfg.validation.scenes[k] = str(training_scene_file(name, file.parent.resolve(), str(file)).resolve())
    return cfg


def with_oracle_warm_start(cfg: DQNTrainConfig, iterations: int, updates: int = 2,
                           dagger_tries: int = 4) -> DQNTrainConfig:
    """The config with a first stage of the heuristic oracle's demonstrations (``--warm-start oracle``).

    DQfD (Hester et al. 2018): the oracle acts; its executed motions are demonstrations for the
    large-margin loss beside the TD and label losses, and the grasps it simulated are labelled tries.
    The stage makes ``updates`` updates per motion (the oracle's motions are slow: it simulates its
    candidates first); it plays every training scene of the run in turn, without scans. Then DAgger: in every later stage the learner acts and ``dagger_tries`` of the
    oracle's grasp candidates are tried on its states too (unless the stage sets ``oracle_tries``).
    """
    from dataclasses import replace

    scenes = list(dict.fromkeys(name for stage in cfg.stages for name in stage_scenes(stage)))
    demo = StageConfig(name="warm-start-oracle", kind="oracle", iterations=int(iterations),
                       scene=scenes[0] if len(scenes) == 1 else scenes,
                       epsilon_start=0.0, epsilon_end=0.0, random_location=0.0, target_location=0.0,
                       updates=int(updates), scan=False)
    later = [replace(s, oracle_tries=s.oracle_tries or int(dagger_tries)) for s in cfg.stages]
    return replace(cfg, stages=[demo, *later])


def warm_started(cfg: DQNTrainConfig) -> bool:
    """Whether a run learns from the oracle (demonstrations or its tries): reported apart from from-scratch runs."""
    return any(s.kind == "oracle" or s.oracle_tries > 0 for s in cfg.stages)
