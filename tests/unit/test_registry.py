import pytest

from iosg_cli.errors import IosgError
from iosg_cli.policy import POLICIES, make_policy


def test_builtin_policies_registered():
    assert {"random", "heuristic"} <= set(POLICIES.names())
    assert make_policy("random").name == "random"


def test_unknown_policy_lists_the_available_ones():
    with pytest.raises(IosgError) as info:
        make_policy("heuristik")
    text = str(info.value)
    assert "did you mean 'heuristic'" in text and "random" in text


def test_heuristic_refuses_to_run_without_the_simulator():
    import numpy as np

    from iosg_cli.policy import TrialContext

    with pytest.raises(RuntimeError, match="privileged"):
        make_policy("heuristic").reset(TrialContext("s", "coordination", 5, np.random.default_rng(0)))

