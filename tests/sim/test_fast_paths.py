"""The per-step fast paths give the numbers their numpy formulations give, bit for bit, and the shared
base states are pybullet's own readings (a replayed episode must not change by a last digit)."""

from __future__ import annotations

import math

import numpy as np

from sim.kitchen import Command
from sim.scene import BaseStates
from sim.transforms import Slerp, conjugate, multiply, norm, rotvec_between, slerp, to_rotvec


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.standard_normal(n)
    return q / np.linalg.norm(q)


def _rotvec_numpy(q: np.ndarray) -> np.ndarray:
    q = -q if q[0] < 0 else q
    s = float(np.linalg.norm(q[1:]))
    return 2.0 * q[1:] if s < 1e-12 else q[1:] * (2.0 * math.atan2(s, q[0]) / s)


def _slerp_numpy(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    d = float(np.dot(a, b))
    if d < 0.0:
        b, d = -b, -d
    if d > 0.9995:
        out = a + s * (b - a)
        return out / np.linalg.norm(out)
    theta = math.acos(min(1.0, d))
    return math.sin((1.0 - s) * theta) / math.sin(theta) * a + math.sin(s * theta) / math.sin(theta) * b


def test_norm_is_numpys_norm_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in (3, 4):
        vs = rng.standard_normal((5000, n)) * 10.0 ** rng.uniform(-8, 3, (5000, 1))
        assert all(norm(v) == float(np.linalg.norm(v)) for v in vs)


def test_rotvec_slerp_and_product_match_their_numpy_formulas():
    rng = np.random.default_rng(1)
    for k in range(3000):
        a = _unit(rng, 4)
        near = a + rng.standard_normal(4) * 10.0 ** rng.uniform(-9, -2)
        b = near / np.linalg.norm(near) if k % 2 else _unit(rng, 4)  # both branches of slerp
        b = -b if k % 3 == 0 else b  # and the far hemisphere
        s = float(rng.uniform())
        assert np.array_equal(slerp(a, b, s), _slerp_numpy(a, b, s))
        assert np.array_equal(Slerp(a, b)(s), slerp(a, b, s))
        r = multiply(a, b)
        assert np.array_equal(r, multiply(a.tolist(), tuple(b)))
        assert np.array_equal(to_rotvec(r), _rotvec_numpy(r))
        error = rotvec_between(a, tuple(b))  # the controller's orientation error
        assert np.array_equal(np.array(error), _rotvec_numpy(multiply(a, conjugate(b))))
    tiny = np.array([-1.0, 1e-14, -2e-14, 0.0])  # the small-angle branch, from the far hemisphere
    assert np.array_equal(to_rotvec(tiny), _rotvec_numpy(tiny))


def test_the_product_takes_columns_of_quaternions_as_the_viewer_passes_them():
    rng = np.random.default_rng(5)
    q = _unit(rng, 4)
    columns = np.stack([_unit(rng, 4) for _ in range(6)], axis=1)  # (4, 6)
    product = multiply(q, columns)
    assert product.shape == (4, 6)
    for j in range(6):
        assert np.array_equal(product[:, j], multiply(q, columns[:, j]))


def test_base_states_read_each_body_once_until_cleared(flip_kitchen):
    state = flip_kitchen.reset(0)
    c, hand = flip_kitchen.client, flip_kitchen.hand.body
    bases = BaseStates(c)
    first = bases[hand]
    pos, xyzw = c.getBasePositionAndOrientation(hand)
    assert first.pos == pos and first.xyzw == xyzw and first.lin == c.getBaseVelocity(hand)[0]
    assert first.quat == (xyzw[3], xyzw[0], xyzw[1], xyzw[2])
    flip_kitchen.step(Command(state.hand_pos + np.array([0.05, 0.0, 0.0]), state.hand_quat))
    assert bases[hand] is first  # the same reading until the world is said to have moved
    bases.clear()
    assert bases[hand].pos == c.getBasePositionAndOrientation(hand)[0] != first.pos
