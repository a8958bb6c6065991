"""``Window.summary``: the percentiles of one ``np.percentile`` call are the values of one call per percentile."""

from __future__ import annotations

import numpy as np
import pytest

from common.stats import Window


@pytest.mark.parametrize("n", [1, 2, 3, 10, 199, 2000, 2500])
def test_summary_is_bit_identical_to_one_percentile_call_each(n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(20):
        w = Window(2000, skip=1)
        values = rng.exponential(size=n + 1) * rng.choice([1e-3, 1.0, 1e3])
        for v in values:
            w.add(v)
        kept = np.asarray(values[1:][-2000:])
        want = {f"x_p{q}": float(np.percentile(kept, q)) for q in (50, 95, 99)} | {"x_max": float(kept.max())}
        got = w.summary("x")
        assert got == want
        assert all(type(v) is float for v in got.values())


def test_empty_window_has_no_summary() -> None:
    assert Window(10).summary("x") == {}
