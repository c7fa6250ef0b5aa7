"""One similarity-matrix cell over seeds, and the collapse warning."""

import pytest

from workers.core.reba.alignment import AlignmentHistory, SpaceAlignment
from workers.core.reba.config import ReBAConfig
from workers.core.reba.diagnostics import collapse_warning
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.transfer.cells import cell_details, row_details
from workers.core.transfer.pairwise import PairAlignment, PairResult

NETS = SpaceAlignment(2, 2, ReBAConfig(hidden_sizes=(4,)))


def _space(collapsed: bool, value: float) -> dict:
    return {
        "reconstruction_ratio": value,
        "mapped_spread": value,
        "code_cosine": value,
        "collapsed": collapsed,
    }


def _pair(score: float, collapse: float, states_collapsed: bool = False) -> PairResult:
    diagnostics = {
        "states": _space(states_collapsed, score),
        "actions": _space(False, 2 * score),
        "collapsed": states_collapsed,
    }
    alignment = PairAlignment(NETS, NETS, AlignmentHistory(), AlignmentHistory(), 0.0, diagnostics)
    similarity = SimilarityResult(score, 1 - score, 10, 2, {"collapse": collapse, "uniform": 0.1})
    return PairResult("e", similarity, alignment)


def test_a_cell_averages_its_seeds() -> None:
    details = cell_details([_pair(0.8, 0.7), _pair(0.6, 0.5, states_collapsed=True)])
    assert details["seeds"] == 2
    assert details["score_std"] == pytest.approx(0.1)
    assert details["reference_scores"] == pytest.approx({"collapse": 0.6, "uniform": 0.1})
    assert details["margin"] == pytest.approx(0.7 - 0.6)
    assert details["diagnostics"]["states"]["mapped_spread"] == pytest.approx(0.7)
    assert details["diagnostics"]["states"]["collapsed"] is True  # any seed
    assert details["diagnostics"]["actions"]["code_cosine"] == pytest.approx(1.4)
    assert details["collapsed"] is True
    with pytest.raises(ValueError, match="at least one seed"):
        cell_details([])


def test_a_row_is_keyed_by_the_callers_ids() -> None:
    rows = [{"a": _pair(0.8, 0.7), "b": _pair(0.5, 0.6)}, {"a": _pair(0.6, 0.7)}]
    details = row_details(rows, {"a": 11, "b": 12})
    assert set(details) == {"11", "12"}
    assert details["11"]["seeds"] == 2 and details["12"]["seeds"] == 1
    assert details["12"]["margin"] == pytest.approx(-0.1)


def test_the_collapse_warning_names_the_collapsed_spaces() -> None:
    healthy = {"states": _space(False, 0.5), "actions": _space(False, 0.5), "collapsed": False}
    assert collapse_warning(healthy) is None
    warning = collapse_warning({**healthy, "states": _space(True, 1.0), "collapsed": True})
    assert warning is not None and warning.startswith("the alignment of states (")
    assert "actions" not in warning and "reward models" in warning
