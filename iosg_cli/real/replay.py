"""The ``replay`` camera and the ``dry-run`` robot: a recorded run played back offline, or a rehearsal with an
operator answering for the gripper."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import read_marker
from iosg_cli.real.drivers import CameraError, DriverContext, Frame, Intrinsics, RobotCommand, RobotError, RobotReply
from iosg_cli.real.record import frame_paths, read_steps


class ReplayCamera:
    """Serves the frames of a ``run-real --record`` folder in the order they were captured."""

    name = "replay"

    def __init__(self, context: DriverContext, path: str | None = None):
        if not path:
            raise IosgError("the replay camera needs the record folder", source="--camera-opt",
                            fix="add --camera-opt path=RECORD_DIR (written by 'iosg run-real --record')")
        self.folder = Path(str(path)).expanduser()
        camera = self.folder / "camera.json"
        if not camera.is_file():
            raise IosgError("not a run-real record (no camera.json)", source=str(self.folder),
                            fix="give a folder written by 'iosg run-real --record'")
        try:
            self._intrinsics = Intrinsics(**json.loads(camera.read_text(encoding="utf-8")))
        except (ValueError, TypeError) as exc:
            raise IosgError(f"camera.json is unreadable: {exc}", source=str(camera),
                            fix="the record is damaged; record the run again") from None
        self.index = 0

    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def capture(self) -> Frame:
        rgb_path, depth_path = frame_paths(self.folder, self.index)
        has_rgb, has_depth = rgb_path.is_file(), depth_path.is_file()
        if has_rgb != has_depth or (not has_rgb and frame_paths(self.folder, self.index + 1)[0].is_file()):
            missing = depth_path if has_rgb else rgb_path
            raise CameraError(f"frame {self.index} is missing from the record: no {missing.parent.name}/{missing.name}",
                              source=f"camera replay {self.folder}",
                              fix="the record is damaged: replay an undamaged copy, or record the run again")
        if not has_rgb:                                # and so no depth either: the record ends here
            raise CameraError(f"the record has no frame {self.index} (it holds {self.index} frames)",
                              source=f"camera replay {self.folder}",
                              fix="the replayed run asked for more frames than the recorded one took: "
                                  "its decisions differ from the record's")
        import cv2

        bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
        try:
            depth = np.load(depth_path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise CameraError(f"{depth_path.name} is unreadable: {exc}", source=f"camera replay {self.folder}",
                              fix="the record is damaged; record the run again") from None
        if bgr is None:
            raise CameraError(f"{rgb_path.name} is unreadable", source=f"camera replay {self.folder}",
                              fix="the record is damaged; record the run again")
        if depth.dtype.kind not in "fiu":             # NaN, inf and 0 are missing readings, repaired later
            raise CameraError(f"frames/{depth_path.name} holds {depth.dtype} values, not depths in metres",
                              source=f"camera replay {self.folder}",
                              fix="the record is damaged (a frame's depth is a float array); record the run again")
        self.index += 1
        return Frame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth.astype(np.float32))

    def close(self) -> None:
        """Nothing to release."""


ANSWERS = {"t": (True, True), "target": (True, True), "o": (True, False), "other": (True, False),
           "n": (False, False), "nothing": (False, False)}
QUESTION = "Did the grasp hold an object? [t] the target, [o] another object, [n] nothing"


class DryRunRobot:
    """Moves nothing: prints each command and asks the operator what a grasp held.

    ``answers`` scripts the replies instead: ``t,n,o`` (one letter per grasp), a text file with one
    answer per line, or a record folder (its replies, push and grasp, in order: a replay).
    """

    name = "dry-run"

    def __init__(self, context: DriverContext, answers: str | None = None):
        self.say, self.ask = context.say, context.ask
        self.replies: list[RobotReply] | None = None
        self.recorded: dict = {}                 # the replayed record's run.json
        self.expected: list[dict | None] = []
        self.grasp_answers: list[str] | None = None
        if answers:
            self._script(str(answers))
        self.sent: list[RobotCommand] = []

    def _script(self, answers: str) -> None:
        path = Path(answers).expanduser()
        if path.is_dir():
            self.recorded = read_marker(path / "run.json") or {}
            steps = [s for s in read_steps(path) if isinstance(s, dict) and s.get("reply")]
            self.replies = [_recorded_reply(s, path / "steps.jsonl") for s in steps]
            self.expected = [s.get("command") for s in steps]
            return
        items = path.read_text(encoding="utf-8").split() if path.is_file() else answers.split(",")
        items = [a.strip().lower() for a in items if a.strip()]
        bad = [a for a in items if a not in ANSWERS]
        if bad:
            raise IosgError(f"unknown answer {bad[0]!r}", source="--robot-opt answers",
                            fix="answer t (the target), o (another object) or n (nothing), e.g. answers=n,t")
        self.grasp_answers = items

    def execute(self, command: RobotCommand) -> RobotReply:
        self.sent.append(command)
        if command.kind == "place":
            self.say(f"dry-run place {command.index}: put the held object down outside the workspace")
            return RobotReply(False, False, {"dry_run": True})
        x, y, z = command.position
        self.say(f"dry-run {command.kind} {command.index}: x {x:.3f} y {y:.3f} z {z:.3f} m, yaw "
                 f"{command.yaw:.3f} rad" + (f", {command.length:.2f} m along ({command.direction[0]:.2f}, "
                                             f"{command.direction[1]:.2f})" if command.kind == "push" else ""))
        if self.replies is not None:
            if not self.replies:
                raise self._ran_out(command)
            expected = self.expected.pop(0)
            if expected is not None and expected != command.to_dict():
                raise RobotError(f"the replay diverged at motion {command.index}: its command differs from the "
                                 "recorded one", source="robot dry-run",
                                 fix="replay with the recorded run's settings (run.json: policy, policy_options, "
                                     "similarity, segmenter, seed, max_motions)")
            return self.replies.pop(0)
        if command.kind != "grasp":
            return RobotReply(False, False, {"dry_run": True})
        if self.grasp_answers is not None:
            if not self.grasp_answers:
                raise RobotError("the scripted answers ran out", source="robot dry-run",
                                 fix="give one answer per grasp in answers=")
            answer = self.grasp_answers.pop(0)
        elif self.ask is not None:
            answer = ""
            while answer not in ANSWERS:
                answer = str(self.ask(QUESTION)).strip().lower()
        else:
            raise RobotError("no operator to ask what the grasp held", source="robot dry-run",
                             fix="run it in a terminal, or script the answers with --robot-opt answers=t,n")
        held, target = ANSWERS[answer]
        return RobotReply(held, target, {"dry_run": True, "answer": answer})

    def _ran_out(self, command: RobotCommand) -> RobotError:
        """The error for a replay that goes on where the recorded run stopped: a larger --max-motions, a record of a
        run that was interrupted or failed, or a record whose steps.jsonl is cut short."""
        limit, status = self.recorded.get("max_motions"), self.recorded.get("status")
        held = command.index                                 # the motions the record has replies for
        fix = ("the replayed run sent more motions than the recorded one; replay with the recorded run's settings "
               "(run.json: policy, policy_options, similarity, segmenter, seed, max_motions)")
        if isinstance(limit, int) and not isinstance(limit, bool):
            if status in ("interrupted", "failed", "stopped", "running") and held < limit:
                ended = "ended without finishing (it was killed)" if status == "running" else f"was {status}"
                fix = (f"the recorded run {ended} after {held} motion(s) (run.json: status, message): " +
                       (f"replay with --max-motions {held} to replay those" if held else "there is nothing to replay"))
            elif held < limit:
                fix = (f"the record holds replies for {held} motion(s) but its run went on (run.json: status "
                       f"{status!r}, max_motions {limit}): its steps.jsonl is cut short; replay with --max-motions "
                       f"{held}, or an undamaged copy of the record" if held else "its steps.jsonl holds no replies")
            else:
                fix = (f"the record was made with --max-motions {limit}: replay with --max-motions {limit} (run.json: "
                       "max_motions), or a smaller limit")
        return RobotError(f"the recorded replies ran out at {command.kind} {command.index}", source="robot dry-run",
                          fix=fix)

    def stop(self) -> None:
        """Nothing moves."""

    def close(self) -> None:
        """Nothing to release."""


def _recorded_reply(step: dict, steps_file: Path) -> RobotReply:
    """The driver reply a record's step holds, checked: ``held`` true or false, ``held_target`` true, false or null,
    ``detail`` an object."""
    reply = step["reply"]
    problem = ("is not an object" if not isinstance(reply, dict) else
               "has no boolean \"held\"" if not isinstance(reply.get("held"), bool) else
               "has a \"held_target\" that is not true, false or null"
               if not isinstance(reply.get("held_target"), (bool, type(None))) else
               "has a \"detail\" that is not an object" if not isinstance(reply.get("detail", {}), dict) else None)
    if problem is not None:
        raise IosgError(f"the recorded reply of motion {step.get('index', '?')} {problem}: {_excerpt(reply)}",
                        source=str(steps_file), field="reply",
                        fix="the record is damaged: replay an undamaged copy, or record the run again")
    return RobotReply(reply["held"], reply.get("held_target"), dict(reply.get("detail", {})))


def _excerpt(value, size: int = 80) -> str:
    text = json.dumps(value) if isinstance(value, (dict, list, str, int, float, bool, type(None))) else repr(value)
    return text[:size] + (" ..." if len(text) > size else "")


__all__ = ["ReplayCamera", "DryRunRobot"]
