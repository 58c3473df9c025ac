"""A robot driver plugin: writes each command iosg sends as one JSON line to a file and reports nothing held.

A starting point for a driver of your own arm: replace ``execute`` with your motion code (the command's
``waypoints`` are straight-line moves of the fingertips' centre in the robot frame) and report what the
gripper holds.
"""

from __future__ import annotations

import json
from pathlib import Path


class CommandLogRobot:
    name = "command-log"

    def __init__(self, context, path: str = "commands.jsonl"):
        from iosg_cli.errors import IosgError

        self.path = Path(str(path))
        self.context = context
        try:
            self.handle = self.path.open("x", encoding="utf-8")     # a new file: never written over
        except FileExistsError:
            raise IosgError(f"{self.path} exists", source="--robot-opt path",
                            fix="give a new file for the command log") from None

    def execute(self, command):
        from iosg_cli.real.drivers import RobotReply

        self.handle.write(json.dumps(command.to_dict()) + "\n")
        self.handle.flush()
        return RobotReply(held=False, held_target=None, detail={"logged_to": str(self.path)})

    def stop(self):
        self.handle.flush()

    def close(self):
        if not self.handle.closed:
            self.handle.close()
