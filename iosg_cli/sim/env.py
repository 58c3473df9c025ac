"""The tabletop environment on pybullet: the ``Environment`` protocol (iosg_cli.env) and a ``TruthSource``.

One ``TabletopEnv`` owns one pybullet client in DIRECT mode (no GUI). It knows
nothing about tasks or policies. Observations carry only what a real robot has;
the ground truth of the last observation comes from ``truth()``, handed
explicitly to tasks, rewards and privileged policies.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iosg_cli import geometry
from iosg_cli.env import LOST, Anomaly, LoadReport, MotionOutcome, StepResult
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.camera import CameraSpec, render
from iosg_cli.sim.client import direct_client, fast_call, pybullet_module
from iosg_cli.sim.gripper import Gripper, HandConfig
from iosg_cli.sim.meshes import default_cache_dir
from iosg_cli.sim.objects import COLLISION_MARGIN, SimObject, spawn
from iosg_cli.sim.primitives import Mover, PrimitiveConfig, PrimitiveOutcome, grasp, push
from iosg_cli.sim.settle import SettleConfig, separate
from iosg_cli.types import Action, GroundTruth, Observation, Primitive, ReferenceView, Workspace

pb = pybullet_module()

TARGET_RAY_GROUP = 2   # collision-filter bit that only the target carries (for footprint rays)
LOAD_CHECK = 12        # steps between at-rest checks while a scene loads (its settle, unchanged by ``settle_check``)
DEFAULT_RESIDUAL = 1e-7  # pybullet's solverResidualThreshold


@dataclass(frozen=True)
class SimConfig:
    time_step: float = 1.0 / 240.0
    solver_iterations: int = 60
    settle_time: float = 1.5          # seconds at most to let objects come to rest
    rest_speed: float = 0.01          # m/s below which an object is at rest
    settle_check: int = 4             # steps between the at-rest checks of a settle after a motion
    # The solver's convergence threshold during motions (pybullet's solverResidualThreshold: the iterations stop
    # once no constraint row's velocity changes by more than its square root, 5.5 mm/s, in an iteration; 1e-7
    # by default, kept while a scene loads): resting contacts then take a few of the 60 iterations. Whether a
    # grasp holds the target changed in 1 of 45 tries against Bullet's default convergence, as often as when
    # the grasp moved by 0.2 mm; where pushed objects end changes by about as much as a push moved by 0.2 mm
    # changes it (benchmarks/bench_motion.py --compare). None: the default throughout.
    motion_residual: float | None = 3e-5
    release_always: bool = False      # open the fingers after every motion (True), or only if they touch something
    # lookahead undoes a try with pybullet's saveState / restoreState (True: contact caches included, so a
    # try leaves no trace at all; 6.5 ms a try with 14 objects), or by resetting every pose and velocity
    # (False: 0.4 ms, but the next motion's contacts start from the try's caches: objects end up to a few mm
    # elsewhere than without the try).
    bullet_save_state: bool = True
    table_color: tuple[float, float, float] = (0.33, 0.33, 0.35)
    hand: HandConfig = field(default_factory=HandConfig)
    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    settle: SettleConfig = field(default_factory=SettleConfig)
    cache_dir: str | None = None

    @classmethod
    def every_step(cls, **changes) -> "SimConfig":
        """Motions with every step simulated: descents from the free height, pushes lifting back to it, fingers
        closing for the whole close time, empty-handed grasps lifting all the way, the solver iterating to
        Bullet's default convergence, the fingers opened after every motion, settles checked every 12 steps
        (benchmarks/bench_motion.py compares them with the defaults)."""
        prims = PrimitiveConfig(approach_buffer=None, release_gap=None, close_until_still=False, free_lift=None)
        return cls(**{"settle_check": 12, "release_always": True, "motion_residual": None, "bullet_save_state": True,
                      "primitives": prims, **changes})


class TabletopEnv:
    """A pybullet tabletop with a camera and a floating parallel-jaw hand."""

    def __init__(self, config: SimConfig | None = None):
        self.config = config or SimConfig()
        self.cache_dir = Path(self.config.cache_dir) if self.config.cache_dir else default_cache_dir()
        self.p = direct_client()
        self.scene: Scene | None = None
        self.workspace = Workspace()
        self.camera = CameraSpec()
        self.objects: dict[int, SimObject] = {}
        self.removed: dict[int, SimObject] = {}
        self.reference: np.ndarray | None = None
        self.reference_view: ReferenceView | None = None
        self.gripper: Gripper | None = None
        self.mover: Mover | None = None
        self.table: int | None = None
        self.load_report: LoadReport | None = None
        self._last: Observation | None = None           # the last observation (step acts on its heightmap)
        self._last_truth: GroundTruth | None = None     # its ground truth (computed when asked for)
        self._last_seg: np.ndarray | None = None        # its camera-image body ids
        self._in_motion = False                         # between ``begin_motion`` and ``end_motion``

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        if self.p is not None:
            try:
                self.p.disconnect()
            except pb.error:
                pass
            self.p = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _reset_world(self) -> None:
        p, cfg = self.p, self.config
        p.resetSimulation()
        p.setGravity(0, 0, -9.81)
        p.setPhysicsEngineParameter(fixedTimeStep=cfg.time_step, numSolverIterations=cfg.solver_iterations,
                                    solverResidualThreshold=DEFAULT_RESIDUAL, deterministicOverlappingPairs=1)
        cx, cy = self.workspace.center
        half = [0.75, 0.75, 0.025]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[*cfg.table_color, 1])
        self.table = p.createMultiBody(0, col, vis, basePosition=[cx, cy, -0.025])
        p.changeDynamics(self.table, -1, lateralFriction=0.5)
        self.gripper = Gripper(p, cfg.hand, self.cache_dir)
        self.mover = Mover(p, self.gripper, cfg.time_step, cfg.primitives)
        self.objects, self.removed = {}, {}
        self._in_motion = False

    def reset(self, scene: Scene, seed: int | np.random.Generator | None = None) -> Observation:
        """Load ``scene`` (per-trial noise from ``seed``) and observe it; ``load_report`` says how it went."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.load(scene, rng)
        return self.observe()

    def load(self, scene: Scene, rng: np.random.Generator | None = None,
             objects: list[ObjectSpec] | None = None, reference: bool = True) -> LoadReport:
        """Build the scene: explicit objects (jittered by ``rng``) or generator drops, then settle."""
        rng = rng or np.random.default_rng(0)
        self.scene, self.workspace, self.camera = scene, scene.workspace, scene.camera
        self._reset_world()
        specs = list(objects if objects is not None else scene.objects)
        if not specs and scene.generator is not None and scene.generator.layout != "drop":
            from iosg_cli.scene.case_layouts import sample_case   # a packed case laid out anew each episode

            specs = sample_case(scene.generator.layout, rng)
        report = LoadReport()
        starts: dict[int, tuple[str, np.ndarray]] = {}      # explicit objects: where they were placed
        if not specs and scene.generator is not None:
            from iosg_cli.scene.generators import sample_objects

            for spec in sample_objects(scene.generator, scene.workspace, rng):
                self.add_object(spec, spec.position, self.p.getQuaternionFromEuler(spec.orientation))
                self._separate(report)
                self.settle(0.4, LOAD_CHECK)
                report.n_objects += 1
        elif specs:
            for spec in specs:
                pos, quat = self._jittered_pose(spec, rng, scene)
                obj = spawn(self.p, spec, self.cache_dir, pos, quat)
                if spec.rest_on_table:
                    self.p.resetBasePositionAndOrientation(obj.body, [pos[0], pos[1], obj.half_height + 0.001], quat)
                self._register(obj)
                starts[obj.body] = (obj.name, np.array(self.p.getBasePositionAndOrientation(obj.body)[0]))
            report.n_objects = len(specs)
            self._separate(report)
            self.settle(every=LOAD_CHECK)
        moved: dict[int, np.ndarray] = {}
        self._track_moves(starts, moved)
        lost = self.check_objects()
        if any(a.invalidates for a in lost) or not self._at_rest():
            report.resettled += 1
            self.settle(self.config.settle_time * 2, LOAD_CHECK)
            self._track_moves(starts, moved)
            lost += self.check_objects()
            if not self._at_rest():
                lost.append(Anomaly("unsettled", "scene", "objects still moving after settling"))
        report.anomalies.extend(lost)
        self._judge_settle(report, starts, moved)
        self.reference = self.render_reference(rng) if reference else None
        self.load_report = report
        self._last, self._last_truth = None, None
        return report

    def _separate(self, report: LoadReport) -> None:
        """Resolve interpenetrations by shifting objects (before any dynamics); remember the deepest."""
        if not self.config.settle.separate:
            return
        found = separate(self.p, set(self.objects), self.config.settle, COLLISION_MARGIN)
        names = {body: obj.name for body, obj in self.objects.items()}
        if found.deepest > report.overlap and found.pair is not None:
            report.overlap = found.deepest
            report.overlap_pair = tuple(names.get(b, "table" if b == self.table else "hand") for b in found.pair)
        if found.gave_up and not any(a.kind == "overlapping" for a in report.anomalies):
            pair = report.overlap_pair or ("?", "?")
            report.anomalies.append(Anomaly(
                "overlapping", "scene",
                f"objects are placed too far into each other ({pair[0]} and {pair[1]} by at least "
                f"{1000 * report.overlap:.0f} mm): separating them would move an object more than "
                f"{100 * self.config.settle.max_displacement:.1f} cm"))

    def _track_moves(self, starts: dict[int, tuple[str, np.ndarray]], moved: dict[int, np.ndarray]) -> None:
        """Record where each placed object still in the scene went, relative to where it was placed."""
        for body, (_, start) in starts.items():
            if body in self.objects:
                moved[body] = np.array(self.p.getBasePositionAndOrientation(body)[0]) - start

    def _judge_settle(self, report: LoadReport, starts, moved: dict[int, np.ndarray]) -> None:
        """The settle report (moves over 1 cm) and the anomalies that make a settle untrustworthy.

        An object placed in the air may fall; one that ends far to the side was flung (or fell off
        what it was placed on): its sideways move is held against the limit.
        """
        cfg = self.config.settle
        report.moved = [(starts[b][0], float(np.linalg.norm(d))) for b, d in moved.items() if np.linalg.norm(d) > 0.01]
        for body, delta in moved.items():
            sideways = float(np.linalg.norm(delta[:2]))
            if sideways > cfg.max_displacement:
                report.anomalies.append(Anomaly(
                    "displaced", starts[body][0],
                    f"moved {100 * sideways:.1f} cm sideways while settling (limit {100 * cfg.max_displacement:.1f} cm)"))
        report.lost = sum(a.kind in LOST for a in report.anomalies)
        limit = cfg.lost_limit(report.n_objects)
        if report.lost > limit:
            report.anomalies.append(Anomaly(
                "scattered", "scene",
                f"{report.lost} of {report.n_objects} objects left the workspace while settling (limit {limit})"))

    def _jittered_pose(self, spec: ObjectSpec, rng: np.random.Generator, scene: Scene):
        """The object's pose with the scene's per-trial noise (x, y and yaw)."""
        pos = np.array(spec.position, dtype=float)
        yaw_offset = 0.0
        if scene.jitter.position > 0:
            pos[:2] += rng.normal(0.0, scene.jitter.position, 2)
        if scene.jitter.yaw > 0:
            yaw_offset = float(rng.normal(0.0, scene.jitter.yaw))
        base = spec.quaternion if spec.quaternion is not None else self.p.getQuaternionFromEuler(spec.orientation)
        quat = self.p.multiplyTransforms([0, 0, 0], self.p.getQuaternionFromEuler([0, 0, yaw_offset]),
                                         [0, 0, 0], base)[1]
        return pos, quat

    def _register(self, obj: SimObject) -> None:
        if obj.is_target:
            self.p.setCollisionFilterGroupMask(obj.body, -1, 1 | TARGET_RAY_GROUP, -1)
        self.objects[obj.body] = obj

    def add_object(self, spec: ObjectSpec, position, orientation) -> SimObject:
        """Spawn one more object (generators drop objects one at a time)."""
        obj = spawn(self.p, spec, self.cache_dir, position, orientation)
        self._register(obj)
        return obj

    # ------------------------------------------------------------ physics helpers
    def settle(self, max_time: float | None = None, every: int | None = None) -> int:
        """Step until every object is at rest (or the time is up), checking every ``every`` steps (default
        ``settle_check``) after the first 24; returns the steps taken."""
        limit = int((max_time or self.config.settle_time) / self.config.time_step)
        every = max(1, int(every or self.config.settle_check))
        steps = 0
        while steps < limit:
            for _ in range(every):
                self.p.stepSimulation()
            steps += every
            if steps >= 24 and self._at_rest():
                break
        return steps

    # ------------------------------------------------------------ motions: how exactly each step is solved
    def begin_motion(self) -> None:
        """From here until ``end_motion`` (``perform`` and ``lookahead`` call it) the solver stops iterating once
        converged to ``SimConfig.motion_residual``."""
        if self.config.motion_residual is not None:
            self.p.setPhysicsEngineParameter(solverResidualThreshold=self.config.motion_residual)
        self._in_motion = True

    def end_motion(self) -> None:
        """Bullet's default convergence again (as while a scene loads)."""
        if self._in_motion and self.config.motion_residual is not None:
            self.p.setPhysicsEngineParameter(solverResidualThreshold=DEFAULT_RESIDUAL)
        self._in_motion = False

    def _at_rest(self) -> bool:
        for body in self.objects:
            lin, ang = self.p.getBaseVelocity(body)
            if np.linalg.norm(lin) > self.config.rest_speed or np.linalg.norm(ang) > 0.5:
                return False
        return True

    def check_objects(self) -> list[Anomaly]:
        """Detect objects that left the workspace, fell through the table or exploded; remove them."""
        found = []
        ws = self.workspace
        for body, obj in list(self.objects.items()):
            pos, _ = self.p.getBasePositionAndOrientation(body)
            lin, _ = self.p.getBaseVelocity(body)
            if pos[2] < -0.02:
                found.append(Anomaly("fell_through", obj.name, f"z = {pos[2]:.3f} m"))
            elif np.linalg.norm(lin) > 3.0 or pos[2] > ws.z[1] + 0.3:
                found.append(Anomaly("exploded", obj.name, f"speed {np.linalg.norm(lin):.1f} m/s, z = {pos[2]:.2f} m"))
            elif not ws.contains_xy(pos[0], pos[1]):
                found.append(Anomaly("left_workspace", obj.name, f"at x = {pos[0]:.3f}, y = {pos[1]:.3f}"))
            else:
                continue
            self.remove(body)
        return found

    def remove(self, body: int) -> None:
        obj = self.objects.pop(body, None)
        if obj is not None:
            self.p.removeBody(body)
            self.removed[body] = obj

    # ------------------------------------------------------------ queries
    @property
    def target(self) -> SimObject | None:
        return next((o for o in self.objects.values() if o.is_target), None)

    def object_by_name(self, name: str) -> SimObject | None:
        return next((o for o in self.objects.values() if o.name == name), None)

    def pose(self, body: int):
        return self.p.getBasePositionAndOrientation(body)

    def target_footprint(self) -> np.ndarray:
        """Heightmap cells under the target (hidden or not), by rays that only hit the target."""
        ws = self.workspace
        rows, cols = ws.shape
        mask = np.zeros((rows, cols), dtype=bool)
        target = self.target
        if target is None:
            return mask
        lo, hi = self.p.getAABB(target.body, -1)
        i0, j0 = geometry.world_to_pixel(lo[0], lo[1], ws)
        i1, j1 = geometry.world_to_pixel(hi[0], hi[1], ws)
        i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1 + 1, rows - 1), min(j1 + 1, cols - 1)
        if i1 < i0 or j1 < j0:
            return mask
        ii, jj = np.mgrid[i0:i1 + 1, j0:j1 + 1]
        xs = ws.x[0] + (jj.ravel() + 0.5) * ws.resolution
        ys = ws.y[0] + (ii.ravel() + 0.5) * ws.resolution
        top, bottom = hi[2] + 0.01, lo[2] - 0.01
        hits = []
        for k in range(0, len(xs), 4000):
            frm = [[x, y, top] for x, y in zip(xs[k:k + 4000], ys[k:k + 4000])]
            to = [[x, y, bottom] for x, y in zip(xs[k:k + 4000], ys[k:k + 4000])]
            hits.extend(self.p.rayTestBatch(frm, to, collisionFilterMask=TARGET_RAY_GROUP))
        hit = np.array([h[0] == target.body for h in hits])
        mask[ii.ravel()[hit], jj.ravel()[hit]] = True
        return mask

    def observe(self) -> Observation:
        """Render the camera and project heightmaps; ``truth()`` then gives this observation's ground truth."""
        rgb, depth, seg, hms = self._render_heightmaps()
        obs = Observation(rgb=rgb, depth=depth, camera=self.camera.info(), heightmaps=hms, workspace=self.workspace,
                          reference=self.reference, reference_view=self.reference_view)
        self._last, self._last_seg, self._last_truth = obs, seg, None
        return obs

    def truth(self) -> GroundTruth:
        """Simulator ground truth of the last observation (object ids, masks, the target's footprint)."""
        if self._last is None:
            self.observe()
        if self._last_truth is None:
            ids = set(self.objects)
            seg = self._last_seg
            seg_obj = np.where(np.isin(seg, list(ids)), seg, -1) if ids else np.full_like(seg, -1)
            seg_hm = geometry.project_map(seg_obj, self._last.heightmaps.source, fill=-1)
            target = self.target
            self._last_truth = GroundTruth(segmentation=seg_obj, seg_heightmap=seg_hm,
                                           target_id=target.body if target else None,
                                           target_footprint=self.target_footprint(), object_ids=sorted(ids))
        return self._last_truth

    # ------------------------------------------------------------ acting
    def step(self, action: Action, depth_hm: np.ndarray | None = None) -> StepResult:
        """Execute a PUSH or GRASP; its pose comes from the last observation's heightmap (or ``depth_hm``)."""
        if depth_hm is None:
            depth_hm = (self._last or self.observe()).heightmaps.depth
        position, theta, surface = self.action_geometry(action, depth_hm)
        return self.perform(action, position, theta, surface)

    def perform(self, action: Action, position, theta: float, surface: float, top: float | None = None) -> StepResult:
        """Execute a primitive at a world pose, then remove what it holds, send the hand home and settle.

        ``top`` is the clutter's highest point the hand keeps clear of (default: measured, ``clutter_top``);
        the ``sim`` robot driver passes the one its command was planned with."""
        try:
            return self._perform(action, position, theta, surface, top)
        finally:
            self.end_motion()

    def _perform(self, action: Action, position, theta: float, surface: float, top: float | None) -> StepResult:
        outcome = self.execute(action.primitive, position, theta, surface, top)
        held = self.objects[outcome.held_body] if outcome.held_body is not None else None
        result = StepResult(action, MotionOutcome(outcome.primitive, np.asarray(outcome.start, float),
                                                  np.asarray(outcome.end, float), bool(outcome.blocked),
                                                  held.name if held else None, int(outcome.sim_steps),
                                                  dict(outcome.details)))
        self._last, self._last_truth = None, None       # the scene changed: observe again
        if held is not None:
            result.grasped, result.grasped_target = held.name, held.is_target
            self.remove(outcome.held_body)
        if self.config.release_always or self._hand_touches():    # release what the fingers still touch
            self.mover.set_opening(self.config.hand.max_opening, 0.05)
        self.mover.go_home()
        self.settle()
        result.anomalies = self.check_objects()
        return result

    def _hand_touches(self) -> bool:
        self.p.performCollisionDetection()
        return any(self.p.getContactPoints(bodyA=self.gripper.body, bodyB=body) for body in self.objects)

    def action_geometry(self, action: Action, depth_hm: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(position, theta, local surface height) of an action on a heightmap."""
        position, theta = geometry.action_pose(action, depth_hm, self.workspace)
        radius = max(1, int(round(0.004 / self.workspace.resolution)))
        return position, theta, geometry.local_height(depth_hm, action.i, action.j, radius)

    def execute(self, primitive: Primitive, position, theta: float, surface: float,
                top: float | None = None) -> PrimitiveOutcome:
        """Run a primitive at a world position without any bookkeeping (used by ``step`` and lookahead).

        Simulator-internal: the outcome names pybullet bodies (``held_body``); ``step`` returns plain data."""
        top = self.clutter_top() if top is None else top
        self.begin_motion()
        if primitive == Primitive.PUSH:
            return push(self.mover, position, theta, surface, top, list(self.objects))
        return grasp(self.mover, position, theta, surface, list(self.objects), top)

    def clutter_top(self) -> float | None:
        """The highest point of any object (m; None without objects): the hand moves freely above it."""
        tops = [self.p.getAABB(body)[1][2] for body in self.objects]
        return float(max(tops)) if tops else None

    @contextmanager
    def lookahead(self):
        """Try things and undo them: the physics state is restored on exit (``SimConfig.bullet_save_state``:
        pybullet's saveState, contact caches included, or every pose and velocity, ``physics_state``)."""
        bullet = self.config.bullet_save_state
        state = self.p.saveState() if bullet else self.physics_state()
        saved = (self.mover.pos.copy(), self.mover.yaw, self.mover.opening)
        last = (self._last, self._last_seg, self._last_truth)
        in_motion = self._in_motion
        try:
            yield self
        finally:
            self._last, self._last_seg, self._last_truth = last
            if bullet:
                self.p.restoreState(stateId=state)
                self.p.removeState(state)
                self.p.performCollisionDetection()    # restoreState leaves the bounding boxes (rays) where the try left them
            else:
                self.restore_physics_state(state)
            if in_motion:
                self.begin_motion()
            else:
                self.end_motion()
            self.mover.pos, self.mover.yaw, self.mover.opening = saved
            self.mover.go_home()

    def physics_state(self) -> dict:
        """Every body's base pose and velocity and its joints' positions and velocities."""
        p = self.p
        pose, velocity = fast_call(p, "getBasePositionAndOrientation"), fast_call(p, "getBaseVelocity")
        joints = fast_call(p, "getJointStates")
        state = {}
        for k in range(p.getNumBodies()):
            body = p.getBodyUniqueId(k)
            n = p.getNumJoints(body)
            state[body] = (pose(body), velocity(body), [s[:2] for s in joints(body, range(n))] if n else [])
        return state

    def restore_physics_state(self, state: dict) -> None:
        """Put every body back as ``physics_state`` found it (the same bodies must exist)."""
        p = self.p
        bodies = {p.getBodyUniqueId(k) for k in range(p.getNumBodies())}
        if bodies != set(state):
            from iosg_cli.errors import SimulationError

            raise SimulationError("bodies were added or removed inside a lookahead: its state cannot be restored",
                                  fix="add or remove bodies outside TabletopEnv.lookahead")
        set_pose, set_velocity = fast_call(p, "resetBasePositionAndOrientation"), fast_call(p, "resetBaseVelocity")
        set_joint = fast_call(p, "resetJointState")
        for body, ((pos, orn), (lin, ang), joints) in state.items():
            set_pose(body, pos, orn)
            set_velocity(body, lin, ang)
            for j, (q, v) in enumerate(joints):
                set_joint(body, j, q, v)

    def visible_target_pixels(self) -> int:
        """Heightmap pixels where the camera sees the target."""
        target = self.target
        if target is None:
            return 0
        _, _, seg, hms = self._render_heightmaps()
        return int((geometry.project_map(seg, hms.source, fill=-1) == target.body).sum())

    def _render_heightmaps(self):
        """Camera images (rgb, depth, body ids) and their heightmaps."""
        rgb, depth, seg = render(self.p, self.camera)
        return rgb, depth, seg, geometry.project_heightmaps(rgb, depth, self.camera.info(), self.workspace)

    def world_points(self, body: int) -> np.ndarray:
        """An object's collision points in the world frame."""
        obj = self.objects[body]
        pos, quat = self.p.getBasePositionAndOrientation(body)
        rot = np.array(self.p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return obj.local_points @ rot.T + np.array(pos)

    # ------------------------------------------------------------ reference image
    def render_reference(self, rng: np.random.Generator) -> np.ndarray | None:
        """The target alone on the table in another pose (or the scene's image file); sets ``reference_view``."""
        scene = self.scene
        self.reference_view = None
        if scene is None:
            return None
        ref = scene.reference
        if ref.mode == "image" and ref.image:
            import cv2

            img = cv2.imread(ref.image, cv2.IMREAD_COLOR)
            if img is None:
                from iosg_cli.errors import SceneError

                raise SceneError("cannot read the reference image", source=ref.image, field="reference.image",
                                 fix="give a PNG or JPEG file")
            rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
            self.reference_view = ReferenceView(rgb, np.zeros(rgb.shape[:2], np.float32),
                                                np.ones(rgb.shape[:2], bool))
            return cv2.resize(rgb, (ref.size, ref.size))
        target = self.target
        if target is None or target.spec is None:
            return None
        yaw = ref.yaw if ref.yaw is not None else float(rng.uniform(-math.pi, math.pi))
        self.reference_view = render_object_alone(target.spec, yaw, self.cache_dir, self.camera,
                                                  self.workspace.center, self.config.table_color)
        return square_crop(self.reference_view, ref.size)


def render_object_alone(spec: ObjectSpec, yaw: float, cache_dir: Path, camera: CameraSpec, centre,
                        table_color=(0.33, 0.33, 0.35)) -> ReferenceView:
    """One object alone at the workspace centre, turned by ``yaw``, seen by the scene's camera."""
    client = direct_client()
    try:
        half = [0.4, 0.4, 0.025]
        col = client.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
        vis = client.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[*table_color, 1])
        client.createMultiBody(0, col, vis, basePosition=[centre[0], centre[1], -0.025])
        obj = spawn(client, spec, cache_dir, (centre[0], centre[1], 0.0), client.getQuaternionFromEuler([0, 0, 0]))
        base = spec.quaternion if spec.quaternion is not None else client.getQuaternionFromEuler(spec.orientation)
        quat = client.multiplyTransforms([0, 0, 0], client.getQuaternionFromEuler([0, 0, yaw]), [0, 0, 0], base)[1]
        client.resetBasePositionAndOrientation(obj.body, [centre[0], centre[1], obj.half_height + 0.001], quat)
        rgb, depth, seg = render(client, camera)
    finally:
        client.disconnect()
    return ReferenceView(rgb, depth, seg == obj.body)


def square_crop(view: ReferenceView, size: int) -> np.ndarray:
    """A square picture around the reference's mask, ``size`` pixels wide."""
    import cv2

    ys, xs = np.nonzero(view.mask)
    rgb = view.rgb
    if len(xs) == 0:
        return cv2.resize(rgb, (size, size))
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    half_side = max(xs.max() - xs.min(), ys.max() - ys.min()) / 2 * 1.3 + 3
    x0, x1 = int(max(0, cx - half_side)), int(min(rgb.shape[1], cx + half_side))
    y0, y1 = int(max(0, cy - half_side)), int(min(rgb.shape[0], cy + half_side))
    return cv2.resize(rgb[y0:y1, x0:x1], (size, size), interpolation=cv2.INTER_AREA)


__all__ = ["TabletopEnv", "SimConfig", "StepResult", "LoadReport", "Anomaly", "LOST", "render_object_alone",
           "square_crop"]
