"""The reference's speed-ups change where numbers sit in memory and when a constant is
computed, never an operation (docs/speed/numpy_reference.md).  These tests check exactly
that, bit for bit (bytes compared, so even the sign of a zero counts), because the numba
backend reproduces the reference to the last bit.
"""
from __future__ import annotations

import numpy as np

from refdem.contact import kernels as K
from refdem.contact import pointwise as P
from refdem.contact.batch import ContactBatch, stack_vectors, vectors
from test_numba_backend import _all_models, _random_batch

VECTOR_FIELDS = ("n", "v_rel", "omega_i", "omega_j")


def _same_bits(a, b) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _column_stored(b: ContactBatch) -> ContactBatch:
    """The same batch with its vectors and history stored column by column."""
    def cols(a):
        out = vectors(a.shape[0])
        out[...] = a
        return out
    kw = {f: getattr(b, f) for f in b.__dataclass_fields__}
    kw.update({f: cols(getattr(b, f)) for f in VECTOR_FIELDS})
    kw["history"] = {k: cols(h) for k, h in b.history.items()}
    c = ContactBatch(**kw)
    c.arm_i, c.arm_j = b.arm_i, b.arm_j
    return c


def test_column_stored_batches_give_the_same_bits_for_every_law():
    """Every sub-model and option combination (over 700), row-stored and column-stored."""
    rng = np.random.default_rng(11)
    count = 0
    for model in _all_models():
        row = _random_batch(rng, 60, dt=1e-5)
        col = _column_stored(row)
        assert col.n.flags.f_contiguous and not row.n.flags.f_contiguous
        f_row, f_col = model.compute(row), model.compute(col)
        for name in ("F_n_elastic", "S_n", "F_n", "F_cohesion", "F_t", "T_i", "T_j", "sliding"):
            assert _same_bits(getattr(f_row, name), getattr(f_col, name)), (model, name)
        for k in row.history:
            assert _same_bits(row.history[k], col.history[k]), (model, k)
        count += 1
    assert count > 700


def test_dot_sums_in_einsums_order():
    """kernels.dot states the order (a0 b0 + a2 b2) + a1 b1, which numpy.einsum("ij,ij->i")
    used before it, for any number of rows and either layout."""
    rng = np.random.default_rng(3)
    for M in list(range(1, 20)) + [1000, 50_001]:
        a = rng.normal(size=(M, 3)) * 10.0 ** rng.integers(-6, 6, size=(M, 3))
        b = rng.normal(size=(M, 3))
        ref = np.einsum("ij,ij->i", a, b)
        assert _same_bits(K.dot(a, b), ref), M
        assert _same_bits(K.dot(np.asfortranarray(a), np.asfortranarray(b)), ref), M


def test_beta_per_material_pair_equals_beta_per_contact():
    """β (Eq. 6) from a per-pair table then gathered equals β computed per contact."""
    rng = np.random.default_rng(5)
    table = rng.uniform(0.05, 1.0, 9)
    table[0] = 1.0
    pair = rng.integers(0, 9, 10_007)
    assert _same_bits(K.beta_from_restitution(table)[pair], K.beta_from_restitution(table[pair]))


def test_stack_vectors_is_pointwise_stack_by_columns():
    t = tuple(np.arange(5.0) + k for k in range(3))
    out = stack_vectors(t, 5)
    assert out.flags.f_contiguous
    assert _same_bits(out, P.stack(t, 5))
