"""Coarse-fine ghost tables (tifish.amr.ghosts, tifish.amr.face_ghosts): the interpolants are
exact on polynomials of their degree, and copies reproduce neighbours exactly (NumPy
evaluation of the host tables, no Taichi)."""
import numpy as np
import pytest

from tifish.amr.face_ghosts import (build_face_ghost_table, canonical_face, canonical_local,
                                    face_dims, face_flat, face_size)
from tifish.amr.ghosts import NestingError, build_ghost_table, concat_tables, normal_weights
from tifish.amr.layout import LevelLayout
from tifish.amr.hierarchy import Hierarchy


def _hier(ratio=4, n0=8):
    # the stencils stay clear of the periodic seams, where a polynomial has no image
    return Hierarchy.from_boxes((n0,) * 3, 1.0 / n0, [((0.25, 0.25, 0.5), (0.75, 0.5, 0.75))],
                                refine_ratio=ratio, block=4 * ratio // 2 if ratio == 2 else 8)


def _fill_cells(lay, origin, fn):
    arr = np.full(lay.size, np.nan)
    flat, G = lay.interior_cells()
    arr[flat] = fn(lay.cell_centres(G, origin))
    return arr


def _apply(t, x, parent):
    out = x.copy()
    for r, row in enumerate(t.rows):
        e = slice(t.ptr[r], t.ptr[r + 1])
        src, par, w = t.src[e], t.from_parent[e] == 1, t.weight[e]
        out[row] = np.sum(w[par] * parent[src[par]]) + np.sum(w[~par] * x[src[~par]])
    return out


def test_normal_weights_match_martin_colella():
    assert np.allclose(normal_weights(4), (8 / 35, 6 / 5, -3 / 7))
    assert np.allclose(normal_weights(2), (8 / 15, 2 / 3, -1 / 5))


@pytest.mark.parametrize("ratio", [2, 4])
def test_cell_ghosts_exact_on_quadratics(ratio):
    h = _hier(ratio)
    crs, fine = h.levels
    # a quadratic without periodic images in reach (the region is far from the box sides)
    fn = lambda X: 1 + X[:, 0] - 2 * X[:, 1] + 3 * X[:, 0] * X[:, 2] + X[:, 1] ** 2
    pc = _fill_cells(crs, h.origin, fn)
    pf = _fill_cells(fine, h.origin, fn)
    t = build_ghost_table(fine, crs, ratio, "all")
    out = _apply(t, pf, pc)
    G = fine.blocks[t.rows // fine.n ** 3] * fine.block + np.stack(
        np.unravel_index(t.rows % fine.n ** 3, (fine.n,) * 3), 1) - fine.ghost
    want = fn(fine.cell_centres(G, h.origin))
    assert np.max(np.abs(out[t.rows] - want)) < 1e-12


def test_face_ghosts_exact_on_quadratics():
    h = _hier(4, n0=16)
    crs, fine = h.levels
    point = lambda X: 0.5 + X[:, 0] ** 2 - X[:, 1] * X[:, 2] + 2 * X[:, 2]
    for axis in range(3):
        # the faces hold means over their h × h squares: on a quadratic, the point value +
        # h²/24 (∂pp + ∂qq) over the face's plane (here ∂xx = 2 on faces not normal to x)
        def fn(X, hh=None):
            return point(X) + (0.0 if axis == 0 else hh ** 2 / 12.0)
        arrs = []
        for lay in (crs, fine):
            a = np.full(face_size(lay, axis), np.nan)
            d = face_dims(lay, axis)
            loc = np.stack(np.meshgrid(*[np.arange(k) for k in d], indexing="ij"), -1)
            loc = loc.reshape(-1, 3)
            for s in range(lay.n_blocks):
                F = lay.blocks[s] * lay.block + loc - lay.ghost
                X = h.origin + (F + 0.5) * lay.h
                X[:, axis] -= 0.5 * lay.h
                own = np.all((loc >= lay.ghost) & (loc <= lay.ghost + lay.block
                             - (np.arange(3) != axis)), axis=1)
                vals = np.where(own, fn(X, lay.h), np.nan)
                a[face_flat(lay, s, loc, axis)] = vals
            arrs.append(a)
        # coarse ghosts from level 0's own table first (periodic copies; far from the fine)
        t0 = build_face_ghost_table(crs, None, 4, axis)
        arrs[0] = _apply(t0, arrs[0], arrs[0])
        t = build_face_ghost_table(fine, crs, 4, axis)
        out = _apply(t, arrs[1], arrs[0])
        slot = t.rows // (np.prod(face_dims(fine, axis)))
        loc = np.stack(np.unravel_index(t.rows % np.prod(face_dims(fine, axis)),
                                        face_dims(fine, axis)), 1)
        F = fine.blocks[slot] * fine.block + loc - fine.ghost
        X = h.origin + (F + 0.5) * fine.h
        X[:, axis] -= 0.5 * fine.h
        assert np.max(np.abs(out[t.rows] - fn(X, fine.h))) < 1e-11


def test_improper_nesting_refused():
    with pytest.raises(NestingError):
        Hierarchy.from_boxes((8, 8, 8), 1.0 / 8, [((0.25, 0.25, 0.25), (0.75, 0.75, 0.75)),
                                                 ((0.25, 0.25, 0.25), (0.5, 0.5, 0.5))],
                             periodic=(False,) * 3)
    # at a wall no margin is needed
    Hierarchy.from_boxes((8, 8, 8), 1.0 / 8, [((0.0, 0.0, 0.0), (0.5, 0.5, 0.5)),
                                             ((0.0, 0.0, 0.0), (0.25, 0.25, 0.25))],
                         periodic=(False,) * 3)


@pytest.mark.parametrize("periodic, block", [((True, True, True), 8), ((True, False, False), 8),
                                             ((True, True, True), 2)])
def test_canonical_local_equals_the_look_up_per_face(periodic, block):
    """The canonical copy of every face slot of every block, found through the block
    neighbours, is the one the per-face look-up finds (random blocks, periodic seams and
    walls)."""
    rng = np.random.default_rng(3)
    blocks = np.asarray([b for b in np.ndindex(4, 3, 3) if rng.random() < 0.55])
    lay = LevelLayout(0.1, tuple(int(c) * block for c in (4, 3, 3)), block, 2, blocks, periodic)
    for axis in range(3):
        d = face_dims(lay, axis)
        loc = np.stack(np.meshgrid(*[np.arange(k) for k in d], indexing="ij"), -1).reshape(-1, 3)
        slot = np.repeat(np.arange(lay.n_blocks), len(loc))
        loc = np.tile(loc, (lay.n_blocks, 1))
        F = lay.blocks[slot] * lay.block + loc - lay.ghost
        want = canonical_face(lay, F, axis)
        assert np.array_equal(canonical_local(lay, slot, loc, axis), want)
        assert (want >= 0).any() and (want < 0).any()


def test_all_ghosts_are_the_face_and_the_rest():
    """The ``all`` table holds the rows of ``face`` and ``rest`` (each ghost once, same
    entries), so it can be assembled from the two."""
    h = _hier(4, n0=16)
    crs, fine = h.levels
    parts = [build_ghost_table(fine, crs, 4, k) for k in ("face", "rest")]
    whole = build_ghost_table(fine, crs, 4, "all")
    joined = concat_tables(*parts)
    assert sorted(joined.rows) == sorted(whole.rows) and len(set(joined.rows)) == len(joined.rows)

    def entries(t):
        return {int(r): (tuple(t.src[t.ptr[i]:t.ptr[i + 1]]), tuple(t.weight[t.ptr[i]:t.ptr[i + 1]]),
                         tuple(t.from_parent[t.ptr[i]:t.ptr[i + 1]])) for i, r in enumerate(t.rows)}
    assert entries(joined) == entries(whole)


@pytest.mark.parametrize("which", ["level 0, walls on two axes", "refined level"])
def test_own_face_rows_are_the_second_copies_of_shared_faces(which):
    """`own_face_rows` keeps exactly the rows at a block's own faces (B + 1 along the axis,
    B across), and each of them copies the canonical copy of the same global face: the second
    copies of faces that two blocks (or a periodic seam) share."""
    from tifish.amr.face_ghosts import own_face_rows
    from tifish.flow.boundary import Boundary

    if which == "refined level":
        h = _hier(4, n0=16)
        parent, lay, sides = h.levels[0], h.levels[1], None
    else:
        blocks = np.asarray(list(np.ndindex(4, 3, 3)))
        lay = LevelLayout(0.1, (32, 24, 24), 8, 2, blocks, (True, False, False))
        parent, sides = None, Boundary.channel(1.0, lateral="freeslip").codes()
    for axis in range(3):
        table = build_face_ghost_table(lay, parent, 4, axis, sides)
        own = own_face_rows(table, lay, axis)
        d = face_dims(lay, axis)

        def local(rows):
            slot, rest = np.divmod(rows, d[0] * d[1] * d[2])
            return slot, np.stack([rest // (d[1] * d[2]), (rest // d[2]) % d[1],
                                   rest % d[2]], -1)
        _, loc = local(table.rows)
        hi = lay.ghost + lay.block + (np.arange(3) == axis)
        inside = np.all((loc >= lay.ghost) & (loc < hi), axis=1)
        assert sorted(own.rows) == sorted(table.rows[inside]) and own.n_rows > 0
        # a copy of the canonical copy of the same face, which is not itself a row
        o_slot, o_loc = local(own.rows)
        F = lay.blocks[o_slot] * lay.block + o_loc - lay.ghost
        assert np.all(np.diff(own.ptr) == 1) and np.all(own.from_parent == 0)
        np.testing.assert_array_equal(own.weight, 1.0)
        np.testing.assert_array_equal(own.src, canonical_face(lay, F, axis))
        assert not np.isin(own.src, table.rows).any()
