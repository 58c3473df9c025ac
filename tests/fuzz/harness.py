"""Settings and checks shared by the fuzz properties.

Budget: ``DEFAULT_EXAMPLES`` examples per in-process property and ``DEFAULT_CLI_EXAMPLES`` per property that
starts ``iosg`` in a subprocess; a failure is shrunk for at most ``SHRINK_SECONDS``. A longer run:
``IOSG_FUZZ_EXAMPLES=N`` (or ``pytest tests/fuzz --fuzz-examples N``) gives N examples to each in-process
property and N / 5 to each subprocess one, and shrinks failures as long as hypothesis likes. Runs are
reproducible: derandomized (the seed comes from the test's name) and without an example database;
``IOSG_FUZZ_SEED=S`` explores other inputs, reproducibly for the same S.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, Phase, event, seed, settings

from iosg_cli.errors import IosgError

DEFAULT_EXAMPLES = 30
DEFAULT_CLI_EXAMPLES = 5
CLI_SHARE = 5                 # with an explicit N: N examples in-process, N // CLI_SHARE through the CLI
EXAMPLE_SECONDS = 30          # one example running longer is a failure (a hang, an exponential blow-up)
CLI_SECONDS = 120
SHRINK_SECONDS = 20          # at default settings, per failing property (see limit_shrinking)
MAX_MESSAGE = 4000            # an error message longer than this is a failure (an input echoed back whole)

PHASES = (Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink)   # no 'explain': time

_option_examples: int | None = None     # --fuzz-examples, set by conftest.py


def configure(examples: int | None) -> None:
    global _option_examples
    _option_examples = examples
    limit_shrinking()


def limit_shrinking() -> None:
    """At default settings, stop shrinking a failure after SHRINK_SECONDS (hypothesis's own limit is 300 s, and
    an input that drives PyYAML into RecursionError costs seconds per try); a long run keeps hypothesis's limit.
    ``IOSG_FUZZ_SHRINK_SECONDS`` overrides. (A private constant of hypothesis: if it goes, nothing changes.)"""
    from hypothesis.internal.conjecture import engine

    env = os.environ.get("IOSG_FUZZ_SHRINK_SECONDS", "").strip()
    if env:
        seconds = int(env)
    elif requested_examples() is None:
        seconds = SHRINK_SECONDS
    else:
        return
    if isinstance(getattr(engine, "MAX_SHRINKING_SECONDS", None), int):
        engine.MAX_SHRINKING_SECONDS = seconds


def requested_examples() -> int | None:
    if _option_examples:
        return _option_examples
    env = os.environ.get("IOSG_FUZZ_EXAMPLES", "").strip()
    return int(env) if env else None


def examples(cli: bool = False) -> int:
    n = requested_examples()
    if n is None:
        return DEFAULT_CLI_EXAMPLES if cli else DEFAULT_EXAMPLES
    return max(1, n // CLI_SHARE) if cli else n


def fuzz(cli: bool = False):
    """Decorator (put it above ``@given``): the suite's hypothesis settings, seeded, no database."""
    chosen_seed = os.environ.get("IOSG_FUZZ_SEED", "").strip()

    def decorate(test):
        test = settings(max_examples=examples(cli), deadline=None, database=None, derandomize=not chosen_seed,
                        suppress_health_check=list(HealthCheck), report_multiple_bugs=True,
                        phases=PHASES)(test)
        if chosen_seed:
            test = seed(int(chosen_seed))(test)
        return test

    return decorate


class ExampleTimeout(Exception):
    """One example ran longer than ``EXAMPLE_SECONDS``."""


@contextlib.contextmanager
def time_limit(seconds: float = EXAMPLE_SECONDS):
    """Raise ExampleTimeout in the main thread after ``seconds`` (and again on exit, should the code under test
    have caught it and turned it into something else)."""
    fired = []

    def alarm(signum, frame):
        fired.append(True)
        raise ExampleTimeout(f"the example ran longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        if fired:
            raise ExampleTimeout(f"the example ran longer than {seconds} s (the exception was swallowed)")


def expect_clean(call, names, max_message: int = MAX_MESSAGE):
    """Run ``call()``: it may return, or raise an IosgError whose text names one of ``names`` and is not huge.

    Any other exception propagates unchanged, so hypothesis reports each distinct one (type and place) with
    its own minimal example. Returns the IosgError, or None when the call succeeded.
    """
    names = [str(n) for n in ([names] if isinstance(names, (str, Path)) else names)]
    with time_limit():
        try:
            call()
            event("succeeded")
            return None
        except IosgError as exc:
            error = exc
        finally:
            keep_subnormals()
    event(f"{type(error).__name__}: {error.message[:28]}")    # --hypothesis-show-statistics lists these
    text = str(error)
    assert len(text) <= max_message, f"the error message is {len(text)} characters long: {text[:300]!r} ..."
    assert any(n in text for n in names), f"the error names none of {names}: {text!r}"
    return error


def keep_subnormals() -> None:
    """Undo ``torch.set_flush_denormal(True)``, which loading a DQN does for the whole process: with
    subnormal floats flushed to zero, hypothesis itself fails drawing floats."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_flush_denormal(False)


@contextlib.contextmanager
def fresh_dir(root: Path):
    """A new empty folder under ``root`` for one example, removed afterwards."""
    path = Path(tempfile.mkdtemp(dir=root))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def environ(**values):
    """Set (value str) or unset (value None) environment variables for the block."""
    old = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = str(v)
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_iosg(args, env: dict | None = None, timeout: float = CLI_SECONDS) -> subprocess.CompletedProcess:
    """``python -m iosg_cli ARGS`` offline, its output decoded leniently (a fuzzed file name may be odd)."""
    full_env = {**os.environ, "HF_HUB_OFFLINE": "1", "COLUMNS": "200", "PYTHONIOENCODING": "utf-8",
                **(env or {})}
    return subprocess.run([sys.executable, "-m", "iosg_cli", *map(str, args)], capture_output=True,
                          encoding="utf-8", errors="replace", env=full_env, timeout=timeout)


TRACEBACK = "Traceback (most recent call last)"


def assert_no_traceback(res: subprocess.CompletedProcess) -> None:
    output = res.stdout + res.stderr
    assert TRACEBACK not in output, f"exit {res.returncode} with a traceback:\n{res.stderr[-3000:]}"


def listing(folder: Path) -> list[str]:
    """Every file and folder under ``folder`` (hidden ones included), relative, sorted."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))
