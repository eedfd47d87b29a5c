"""The B-spline -> Bezier matrix A(d, n) (15)-(17), its shipped bank and the user cache."""

import logging
import multiprocessing
import os
import sys

import numpy as np
import pytest
from scipy.interpolate import BSpline

from polytope_planner.errors import InvalidParameterError
from polytope_planner.path import bezier_matrix as cv
from polytope_planner.path.bspline import bezier_evaluate, clamped_uniform_knots

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA_DIR = os.path.join(REPO, "src", "polytope_planner", "path", "conversion_data")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private, empty user cache; the in-memory LRU forgets everything around the test."""
    d = tmp_path / "cache"
    monkeypatch.setenv("POLYTOPE_PLANNER_CACHE", str(d))
    cv.clear_memory_cache()
    yield d
    cv.clear_memory_cache()


# ----------------------------------------------------------------------------- exactness
@pytest.mark.parametrize("d", range(1, 6))
@pytest.mark.parametrize("n_extra", [0, 1, 2, 3, 5, 9, 40, 200])
def test_bezier_pieces_are_the_bspline(d, n_extra, cache):
    n = d + 1 + n_extra
    rng = np.random.default_rng(7 * d + n_extra)
    P = rng.uniform(-1, 1, size=(n, 2))
    Pb = cv.to_bezier(P, d)
    assert Pb.shape == ((n - d) * d + 1, 2)  # (17)
    A = cv.conversion_matrix(d, n)
    np.testing.assert_allclose(Pb, A.T @ P, atol=1e-14)  # (16): Pbar = P A
    t = np.concatenate([np.linspace(0, 1, 1001), rng.uniform(0, 1, 200)])
    ref = BSpline(clamped_uniform_knots(n, d), P, d)(t)
    assert np.abs(bezier_evaluate(Pb, d, t) - ref).max() <= 1e-12
    # (18): every interval starts at its first Bezier point
    m = n - d
    np.testing.assert_allclose(
        BSpline(clamped_uniform_knots(n, d), P, d)(np.arange(m + 1) / m), Pb[::d], atol=1e-12
    )


def test_degree_two_example_of_reference_1():
    """[1] (25): the three kinds of blocks of a degree-2 spline, n >= 4."""
    first = [[1, 0, 0], [0, 1, 0.5], [0, 0, 0.5]]
    last = [[0.5, 0, 0], [0.5, 1, 0], [0, 0, 1]]
    middle = [[0.5, 0, 0], [0.5, 1, 0.5], [0, 0, 0.5]]
    for n in range(4, 15):
        blocks = cv.compute_conversion_blocks(2, n)
        assert blocks.shape == (n - 2, 3, 3)
        np.testing.assert_array_equal(blocks[0], first)
        np.testing.assert_array_equal(blocks[-1], last)
        for j in range(1, n - 3):
            np.testing.assert_array_equal(blocks[j], middle)


@pytest.mark.parametrize("d", range(1, 6))
def test_single_interval_is_the_identity(d):
    """[1] (26): A(d, d + 1) = I."""
    np.testing.assert_array_equal(cv.conversion_matrix(d, d + 1), np.eye(d + 1))
    np.testing.assert_array_equal(cv.compute_conversion_blocks(d, d + 1)[0], np.eye(d + 1))


@pytest.mark.parametrize("d", range(1, 6))
def test_blocks_are_convex_combinations(d):
    """Columns are convex weights: the Bezier hull lies in the B-spline hull (19)."""
    for n in (d + 1, d + 2, 2 * d + 1, 3 * d + 7):
        B = cv.compute_conversion_blocks(d, n)
        assert B.min() >= 0.0 and B.max() <= 1.0
        np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-15)


def test_sparse_and_dense_agree(cache):
    for d, n in ((2, 9), (3, 4), (5, 31), (4, 70)):
        np.testing.assert_array_equal(
            cv.conversion_matrix_sparse(d, n).toarray(), cv.conversion_matrix(d, n)
        )


def test_bad_arguments_are_rejected():
    with pytest.raises(InvalidParameterError, match="degree"):
        cv.conversion_blocks(0, 5)
    with pytest.raises(InvalidParameterError, match="degree"):
        cv.conversion_blocks(9, 12)
    with pytest.raises(InvalidParameterError, match="control points"):
        cv.conversion_blocks(3, 3)


# ----------------------------------------------------------------------------- the bank
def test_the_shipped_bank():
    names = sorted(os.listdir(DATA_DIR))
    assert names == ["A_d2.npz", "A_d3.npz", "A_d4.npz", "A_d5.npz"]
    total = sum(os.path.getsize(os.path.join(DATA_DIR, f)) for f in names)
    assert total < 1024 * 1024
    count = 0
    cv.clear_memory_cache()
    for d in cv.BANK_DEGREES:
        bank = cv.load_bank(d)
        assert sorted(bank) == list(range(d + 1, cv.BANK_MAX_N + 1))
        for n, blocks in bank.items():
            np.testing.assert_array_equal(blocks, cv.compute_conversion_blocks(d, n))
        count += len(bank)
    assert count == 250 and cv.BANK_MAX_N >= 60


def test_lookup_order_bank_then_cache_then_computed(cache):
    assert cv.conversion_source(3, 20) == "bank"
    assert not cache.exists() or not list(cache.iterdir())  # bank hits write nothing
    assert cv.conversion_source(3, 123) == "computed"
    assert (cache / "A_d3_n123.npz").exists()
    assert cv.conversion_source(1, 7) == "computed"  # degree 1 is not in the bank
    cv.clear_memory_cache()
    assert cv.conversion_source(3, 123) == "cache"
    np.testing.assert_array_equal(
        cv.conversion_blocks(3, 123), cv.compute_conversion_blocks(3, 123)
    )
    # never written into the package folder
    assert sorted(os.listdir(DATA_DIR)) == ["A_d2.npz", "A_d3.npz", "A_d4.npz", "A_d5.npz"]


def test_cached_blocks_are_read_only(cache):
    b = cv.conversion_blocks(4, 90)
    with pytest.raises(ValueError):
        b[0, 0, 0] = 7.0
    with pytest.raises(ValueError):
        cv.conversion_blocks(4, 20)[0, 0, 0] = 7.0


def test_cache_directory_precedence(monkeypatch, tmp_path):
    monkeypatch.delenv("POLYTOPE_PLANNER_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cv.cache_dir() == str(tmp_path / "xdg" / "polytope_planner")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cv.cache_dir() == str(tmp_path / "home" / ".cache" / "polytope_planner")
    monkeypatch.setenv("POLYTOPE_PLANNER_CACHE", str(tmp_path / "explicit"))
    assert cv.cache_dir() == str(tmp_path / "explicit")


def test_corrupt_cache_file_is_recomputed(cache):
    cache.mkdir(parents=True)
    (cache / "A_d2_n77.npz").write_bytes(b"not a zip file")
    np.testing.assert_array_equal(cv.conversion_blocks(2, 77), cv.compute_conversion_blocks(2, 77))
    assert cv.conversion_source(2, 77) == "computed"
    cv.clear_memory_cache()
    assert cv.conversion_source(2, 77) == "cache"  # replaced by a good file
    # a valid file with the wrong content is rejected too
    np.savez(cache / "A_d2_n78.npz", degree=2, n=78, blocks=np.zeros((3, 3, 3)))
    np.testing.assert_array_equal(cv.conversion_blocks(2, 78), cv.compute_conversion_blocks(2, 78))


def test_unwritable_cache_still_returns_the_matrix(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv("POLYTOPE_PLANNER_CACHE", str(blocker / "sub"))
    cv.clear_memory_cache()
    try:
        np.testing.assert_array_equal(
            cv.conversion_blocks(5, 99), cv.compute_conversion_blocks(5, 99)
        )
    finally:
        cv.clear_memory_cache()


def _worker(args):
    cache_dir, jobs = args
    os.environ["POLYTOPE_PLANNER_CACHE"] = cache_dir
    bad_files = []

    class Count(logging.Handler):
        def emit(self, record):
            bad_files.append(record.getMessage())

    logging.getLogger(cv.__name__).addHandler(Count(logging.WARNING))
    cv.clear_memory_cache()
    out = []
    for d, n in jobs:
        for _ in range(3):  # compute, then read back what the others wrote meanwhile
            cv.clear_memory_cache()
            b = cv.conversion_blocks(d, n)
            out.append(bool(np.array_equal(b, cv.compute_conversion_blocks(d, n))))
    return out, bad_files


def test_concurrent_planners_do_not_corrupt_the_cache(tmp_path):
    jobs = [(d, n) for d in (1, 2, 3, 4, 5) for n in (70, 71, 150)]
    ctx = multiprocessing.get_context("spawn" if sys.platform == "darwin" else "fork")
    with ctx.Pool(4) as pool:
        # every worker writes and reads the same files at the same time
        results = pool.map(_worker, [(str(tmp_path), jobs[k:] + jobs[:k]) for k in range(4)])
    assert all(all(ok) for ok, _ in results)
    # a reader never saw a partial file (each would have been logged and recomputed)
    assert [bad for _, bad in results] == [[]] * 4
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == sorted("A_d%d_n%d.npz" % job for job in jobs)  # no temporary left over
    for d, n in jobs:
        with np.load(tmp_path / ("A_d%d_n%d.npz" % (d, n))) as z:
            np.testing.assert_array_equal(z["blocks"], cv.compute_conversion_blocks(d, n))


def test_save_script_check_and_regenerate(tmp_path):
    sys.path.insert(0, os.path.join(REPO, "scripts"))
    try:
        import save_conversion_matrix as script
    finally:
        sys.path.pop(0)
    assert script.main(["--check"]) == 0  # the shipped bank is up to date
    out = tmp_path / "bank"
    assert script.main(["--degrees", "3", "--max-n", "12", "--out", str(out)]) == 0
    bank = cv.load_bank(3, str(out))
    assert sorted(bank) == list(range(4, 13))
    assert script.main(["--degrees", "3", "--max-n", "13", "--out", str(out), "--check"]) == 1
