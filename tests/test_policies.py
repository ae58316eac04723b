"""Selection policies as strategies: one table, one class per policy, one list of names."""

from __future__ import annotations

import numpy as np
import pytest

from mrcps import rulefile, selection
from mrcps.errors import ConfigError
from mrcps.policies import POLICIES, STRATEGIES, SelectionPolicy, strategy
from mrcps.selection import Candidate, check_policy, select


def test_the_names_are_the_table_and_every_module_shares_them() -> None:
    assert POLICIES == tuple(STRATEGIES) == ("priority", "strength", "random", "bid")
    assert selection.POLICIES is POLICIES
    assert rulefile.POLICIES is POLICIES


def test_each_policy_is_its_own_strategy_and_says_whether_it_draws() -> None:
    assert len({type(s) for s in STRATEGIES.values()}) == len(POLICIES)
    assert all(isinstance(s, SelectionPolicy) and s.name == n for n, s in STRATEGIES.items())
    assert {n for n, s in STRATEGIES.items() if s.draws} == {"strength", "random"}


def test_an_unknown_policy_is_a_config_error_naming_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown selection policy 'lifo': expected one of priority, strength"):
        strategy("lifo")
    with pytest.raises(ConfigError, match="unknown selection policy"):
        check_policy("lifo")


@pytest.mark.parametrize("policy", POLICIES)
def test_a_policy_draws_random_numbers_over_capacity_exactly_when_it_says_so(policy: str) -> None:
    cands = [Candidate(m, m % 3, 1.0 + m, m) for m in range(1, 9)]
    chosen = select([], cands, 3, policy, np.random.default_rng(0))
    assert len(chosen.kept) == 3 and len(chosen.dropped) == 5
    assert chosen.drew_random is strategy(policy).draws


def test_priority_keeps_the_highest_priorities_and_bid_the_highest_bids() -> None:
    cands = [Candidate(1, 0, 9.0, 0), Candidate(2, 5, 1.0, 1), Candidate(3, 5, 2.0, 2)]
    rng = np.random.default_rng(0)
    assert sorted(select([], cands, 2, "priority", rng).kept) == [2, 3]
    assert sorted(select([], cands, 2, "bid", rng).kept) == [1, 3]
