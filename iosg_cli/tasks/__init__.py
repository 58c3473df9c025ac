"""Subtasks of the paper: success rules, motion limits, domain features and rewards."""

from iosg_cli.tasks.task import Task, TaskState, make_task  # noqa: F401
