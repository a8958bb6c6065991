"""The 3D point encoding, the timestep encoding and masked attention pooling."""

from __future__ import annotations

import math

import pytest
import torch

from hommi.model.attention_pool import MaskedAttentionPool
from hommi.model.encoding import point_encoding, timestep_encoding


def test_point_encoding_values_and_layout() -> None:
    p = torch.tensor([[0.5, -1.0, 2.0]])
    e = point_encoding(p, octaves=3, base_frequency=1.0)
    assert e.shape == (1, 18) and e.dtype == torch.float32
    expected = []
    for c in (0.5, -1.0, 2.0):
        expected += [math.sin(c * f) for f in (1, 2, 4)] + [math.cos(c * f) for f in (1, 2, 4)]
    torch.testing.assert_close(e[0], torch.tensor(expected), atol=1e-6, rtol=0)


def test_point_encoding_separates_nearby_points_and_is_bounded() -> None:
    pts = torch.randn(4, 100, 3)
    e = point_encoding(pts, octaves=10)
    assert e.shape == (4, 100, 60)
    assert e.abs().max() <= 1.0
    # sin^2 + cos^2 = 1 for each coordinate and frequency
    s, c = e.view(4, 100, 3, 2, 10).unbind(3)
    torch.testing.assert_close(s**2 + c**2, torch.ones_like(s))
    a, b = (
        point_encoding(torch.tensor([0.30, 0.0, 1.0]), 10),
        point_encoding(torch.tensor([0.31, 0.0, 1.0]), 10),
    )
    assert (a - b).norm() > 0.1  # 1 cm apart is distinguishable with the 2^9 rad/m octave


def test_timestep_encoding() -> None:
    e = timestep_encoding(torch.tensor([0.0, 50.0, 99.0]), 32)
    assert e.shape == (3, 32)
    torch.testing.assert_close(e[0], torch.cat([torch.ones(16), torch.zeros(16)]))
    assert not torch.allclose(e[1], e[2])
    assert timestep_encoding(torch.tensor([1.0]), 33).shape == (1, 33)


@pytest.fixture
def pool() -> MaskedAttentionPool:
    torch.manual_seed(0)
    return MaskedAttentionPool(in_dim=12, pool_dim=8, num_queries=2, out_dim=6)


def test_masked_tokens_do_not_change_the_pooled_feature(pool: MaskedAttentionPool) -> None:
    x = torch.randn(2, 10, 12)
    keep = torch.ones(2, 10, dtype=torch.bool)
    keep[:, 6:] = False
    y = pool(x, keep)
    x2 = x.clone()
    x2[:, 6:] = torch.randn(2, 4, 12) * 100
    torch.testing.assert_close(pool(x2, keep), y)
    torch.testing.assert_close(pool(x[:, :6], keep[:, :6]), y)
    x3 = x.clone()
    x3[:, 0] += 1.0
    assert not torch.allclose(pool(x3, keep), y)


def test_all_masked_rows_give_the_empty_embedding_not_nan(pool: MaskedAttentionPool) -> None:
    with torch.no_grad():
        pool.empty.copy_(torch.arange(6.0))
    x = torch.randn(3, 10, 12, requires_grad=True)
    keep = torch.ones(3, 10, dtype=torch.bool)
    keep[1] = False
    y = pool(x, keep)
    assert torch.isfinite(y).all()
    torch.testing.assert_close(y[1], torch.arange(6.0))
    y.sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()
    assert x.grad[1].abs().sum() == 0 and x.grad[0].abs().sum() > 0
