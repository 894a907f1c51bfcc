"""Property tests of the independent exact-search oracle ``verify``."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gaitjax_verify import brute_force, dense_triple_costs, dp_optimum, k_best, numpy_triple_costs, triple_cost_reference

# integer costs 0..5 (ties) with ~1/3 forbidden entries
_ENTRY = st.integers(0, 8).map(lambda v: math.inf if v > 5 else float(v))


@st.composite
def cost_arrays(draw):
    n = draw(st.integers(3, 6))
    m = draw(st.integers(1, 4))
    return draw(hnp.arrays(np.float64, (n - 2, m, m, m), elements=_ENTRY))


@settings(max_examples=150, deadline=None)
@given(cost_arrays())
def test_dp_and_k_best_match_brute_force(C):
    bf = brute_force(C)
    if not bf:
        with pytest.raises(ValueError, match="no feasible path"):
            dp_optimum(C)
        with pytest.raises(ValueError, match="no feasible path"):
            k_best(C, 3)
        return
    assert dp_optimum(C) == bf[0]
    for k in range(1, 7):
        assert k_best(C, k) == bf[:k] == brute_force(C, k)
    assert all(math.isfinite(c) for c, _ in bf)
    assert bf == sorted(bf)


def test_ties_are_broken_lexicographically():
    C = np.zeros((2, 2, 2, 2))  # every path costs 0
    paths = [p for _, p in k_best(C, 16)]
    assert paths == sorted(paths) and len(paths) == 16
    assert dp_optimum(C) == (0.0, (0, 0, 0, 0))
    C[:, 0] = np.inf  # C[i, a=0]: x_0 = 0 and x_1 = 0 forbidden
    assert dp_optimum(C) == (0.0, (1, 1, 0, 0))
    C[1, :, :, 0] += 1.0  # x_3 = 0 now costs 1
    assert k_best(C, 2) == [(0.0, (1, 1, 0, 1)), (0.0, (1, 1, 1, 1))]


def test_fewer_than_k_paths():
    C = np.full((1, 2, 2, 2), np.inf)
    C[0, 1, 0, 1] = 2.0
    C[0, 0, 1, 1] = 2.0
    assert k_best(C, 5) == [(2.0, (0, 1, 1)), (2.0, (1, 0, 1))]
    C[:] = np.inf
    with pytest.raises(ValueError, match="no feasible path"):
        k_best(C, 1)
    assert brute_force(C) == []


@pytest.mark.parametrize(
    "shape, match",
    [((2, 2, 2), "4-D"), ((1, 2, 3, 2), "equal"), ((0, 2, 2, 2), "N-2 >= 1"), ((1, 0, 0, 0), "M >= 1")],
)
def test_shape_validation(shape, match):
    for f in (dp_optimum, lambda C: k_best(C, 1), brute_force):
        with pytest.raises(ValueError, match=match):
            f(np.zeros(shape))


def test_value_validation():
    C = np.zeros((1, 2, 2, 2))
    for bad in (0, -1, 1.5, True, None):
        with pytest.raises(ValueError, match="k must be"):
            k_best(C, bad)
    C[0, 0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        dp_optimum(C)
    with pytest.raises(ValueError, match="refuses"):
        brute_force(np.zeros((20, 3, 3, 3)))


SEGMENTS = [(0, 1), (1, 2), (2, 3), (1, 4)]


def _loop_dense(pos, mask, allowed, unary, dt):
    n, m = pos.shape[:2]
    out = np.empty((n - 2, m, m, m))
    for i in range(n - 2):
        for a in range(m):
            for b in range(m):
                for c in range(m):
                    ok = mask[i, a] and mask[i + 1, b] and mask[i + 2, c] and allowed[i, a, b] and allowed[i + 1, b, c]
                    if not ok:
                        out[i, a, b, c] = np.inf
                        continue
                    v = triple_cost_reference(pos[i, a], pos[i + 1, b], pos[i + 2, c], SEGMENTS, dt) + unary[i + 2, c]
                    if i == 0:
                        v += unary[0, a] + unary[1, b]
                    out[i, a, b, c] = v
    return out


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_dense_matches_loop_reference(seed):
    rng = np.random.default_rng(seed)
    n, m, j, dt = 4, 3, 5, 1 / 30
    pos = rng.normal(scale=0.5, size=(n, m, j, 3))
    mask = rng.random((n, m)) > 0.2
    pos[~mask] = np.nan  # padding content must not leak
    allowed = rng.random((n - 1, m, m)) > 0.2
    unary = rng.random((n, m))
    got = dense_triple_costs(pos, mask, SEGMENTS, dt, allowed=allowed, unary=unary)
    want = _loop_dense(pos, mask, allowed, unary, dt)
    assert got.shape == (n - 2, m, m, m)
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=1e-12)
    # defaults: everything allowed, no unary
    plain = dense_triple_costs(np.nan_to_num(pos), np.ones((n, m), bool), SEGMENTS, dt)
    assert np.isfinite(plain).all()


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_cost_invariant_to_per_frame_translation(seed):
    rng = np.random.default_rng(seed)
    pa, pb, pc = rng.normal(size=(3, 5, 3))
    ta, tb, tc = rng.normal(scale=3.0, size=(3, 1, 3))
    dt = 0.04
    ref = triple_cost_reference(pa, pb, pc, SEGMENTS, dt)
    assert ref > 0
    assert math.isclose(triple_cost_reference(pa + ta, pb + tb, pc + tc, SEGMENTS, dt), ref, rel_tol=1e-9)
    got = numpy_triple_costs((pa + ta)[None], (pb + tb)[None], (pc + tc)[None], SEGMENTS, dt)
    assert got.shape == (1, 1, 1)
    assert math.isclose(got[0, 0, 0], ref, rel_tol=1e-9)


def test_reference_formula_by_hand():
    # one segment along x, rotating to y then to z: |y x z - x x y| = |x - z| = sqrt(2)
    pa = np.array([[0.0, 0, 0], [1, 0, 0]])
    pb = np.array([[0.0, 0, 0], [0, 1, 0]])
    pc = np.array([[0.0, 0, 0], [0, 0, 1]])
    assert math.isclose(triple_cost_reference(pa, pb, pc, [(0, 1)], 0.5), math.sqrt(2) / 0.25)
    assert triple_cost_reference(pa, pa, pa, [(0, 1)], 0.5) == 0.0


def test_dense_validation():
    pos = np.zeros((3, 2, 2, 3))
    mask = np.ones((3, 2), bool)
    with pytest.raises(ValueError, match="N >= 3"):
        dense_triple_costs(pos[:2], mask[:2], [(0, 1)], 0.1)
    with pytest.raises(ValueError, match="mask"):
        dense_triple_costs(pos, mask[:, :1], [(0, 1)], 0.1)
    with pytest.raises(ValueError, match="allowed"):
        dense_triple_costs(pos, mask, [(0, 1)], 0.1, allowed=np.ones((3, 2, 2), bool))
    with pytest.raises(ValueError, match="unary"):
        dense_triple_costs(pos, mask, [(0, 1)], 0.1, unary=np.zeros(3))
    with pytest.raises(ValueError, match="segment"):
        dense_triple_costs(pos, mask, [(0, 2)], 0.1)
    with pytest.raises(ValueError, match="dt"):
        dense_triple_costs(pos, mask, [(0, 1)], 0.0)


def test_verify_is_independent_of_gaitjax():
    import pathlib

    import gaitjax_verify as verify

    for f in pathlib.Path(verify.__file__).parent.glob("*.py"):
        text = f.read_text()
        assert "import gaitjax" not in text and "from gaitjax" not in text
