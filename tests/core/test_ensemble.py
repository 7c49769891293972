"""results/ensemble.py: members, spreads, and the work spread over processes."""

import dataclasses
import functools

import pytest

from ddpc_experiment.results.ensemble import Spread, format_value, run_members, spreads


def _square_plus(offset, member):
    return member * member + offset


def test_members_run_in_worker_processes_in_member_order():
    assert run_members(functools.partial(_square_plus, 1), 5, workers=2) == [1, 2, 5, 10, 17]
    assert run_members(functools.partial(_square_plus, 0), 1) == [0]


def test_an_empty_ensemble_is_refused():
    with pytest.raises(ValueError, match="0 members: valid is 1 or more"):
        run_members(functools.partial(_square_plus, 0), 0)


def test_a_spread_by_hand():
    spread = Spread((3.0, 1.0, 2.0, 10.0))
    assert (spread.median, spread.low, spread.high) == (2.5, 1.0, 10.0)
    assert spread.relative_width == pytest.approx(9.0 / 2.5)
    assert spread.format(".1f") == "2.5 [1.0, 10.0]"
    assert Spread((2.0, 2.0)).format(".1f") == "2.0"  # every member agrees: one value
    assert Spread((2.01, 2.02)).format(".1f") == "2.0"  # they agree to the digits shown
    assert format_value(1.25, ".2f") == "1.25" and format_value(float("nan")) == "nan"


@dataclasses.dataclass
class _Row:
    name: str
    e2: float
    offsets: tuple


def test_spreads_keep_the_records_shape():
    records = [{"a": _Row("x", 1.0, (0.1, -0.1)), "n": 3}, {"a": _Row("x", 3.0, (0.3, -0.2)), "n": 4}]
    result = spreads(records)
    assert result["n"] == Spread((3.0, 4.0))
    assert result["a"]["name"] == "x"  # not a number: member 0's
    assert result["a"]["e2"] == Spread((1.0, 3.0))
    assert result["a"]["offsets"] == (Spread((0.1, 0.3)), Spread((-0.1, -0.2)))
