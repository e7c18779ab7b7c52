"""Training with few labels degrades gracefully: fewer folds, then shorter blocks, with the
reason kept for the model card; refused only when every slip lies in one 5 s stretch."""

from __future__ import annotations

import numpy as np
import pytest

from prepare.errors import Conflict
from prepare.train import LabelledData
from prepare.train._cv import grouping as groups_of  # the fold choice, private to training

S = 1_000_000_000


def _data(slip_seconds: list[float], minutes: float = 2.0) -> LabelledData:
    t = np.arange(0, int(minutes * 60 * S), S // 10, dtype=np.int64)
    y = np.zeros(len(t), np.int8)
    for s in slip_seconds:
        y[int(s * 10) : int(s * 10) + 3] = 1
    run = np.ones(len(t), np.int64)
    return LabelledData(
        X=np.zeros((len(t), 1)),
        y=y,
        weight=np.ones(len(t)),
        run=run,
        block=run * 100_000 + t // (20 * S),
        t_ns=t,
        sites={1: ""},
        snapshot="x",
        counts={},
    )


def test_enough_blocks_keep_five_folds():
    _, folds, info = groups_of(_data([5, 25, 45, 65, 85, 105]), 5)
    assert (folds, info["groups"], info["why"]) == (5, "20 s blocks", None)


def test_three_blocks_give_three_folds_and_say_why():
    groups, folds, info = groups_of(_data([5, 25, 45]), 5)
    assert folds == 3 and "3 time blocks of 20 s" in info["why"] and "3-fold" in info["why"]
    assert len(np.unique(groups[_data([5, 25, 45]).y == 1])) == 3


def test_one_block_falls_back_to_five_second_blocks():
    groups, folds, info = groups_of(_data([1, 7, 13, 18]), 5)
    assert info["groups"] == "5 s blocks" and folds == 4 and "5 s" in info["why"]


def test_one_short_stretch_is_refused_with_the_reason():
    with pytest.raises(Conflict, match="one 5 s stretch"):
        groups_of(_data([1, 2]), 5)
