"""The mutation check (tests/mutation/run_mutations.py): every deliberate bug is caught."""
from __future__ import annotations

import pytest

from tests.dem_cases.conftest import needs_liggghts
from tests.mutation import run_mutations as rm


@pytest.mark.parametrize("m", rm.MUTATIONS, ids=lambda m: m.name)
def test_each_mutation_still_applies(m):
    """Each mutation's line is in the tree exactly once and its catching tests exist (a source edit
    that moves the line must update the mutation, not silently drop it)."""
    assert (rm.ROOT / m.path).read_text().count(m.old) == 1, m.path
    assert m.old != m.new and m.tests
    for node in m.tests:
        path, _, name = node.partition("::")
        assert rm.SELF_MADE_REFERENCES not in name
        assert f"def {name}(" in (rm.ROOT / path).read_text(), node


@pytest.mark.slow
@pytest.mark.liggghts
@needs_liggghts
def test_every_mutation_is_caught():
    """All named tests pass on an unmutated copy, and each mutation makes at least one of them fail
    (4-9 minutes: one copy per mutation, numba recompiles there, LIGGGHTS for the store)."""
    result = rm.check(log=lambda line: None)
    assert all(v == "passed" for v in result["baseline"].values()), result["baseline"]
    missed = {r["mutation"]: r["outcome"] for r in result["mutations"] if not r["caught_by"]}
    assert not missed
