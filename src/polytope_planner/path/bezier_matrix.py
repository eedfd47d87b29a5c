"""The B-spline -> Bézier conversion matrix ``A(d, n)`` and its bank (paper (15)-(17)).

``Pbar = P A(d, n)`` maps the ``n`` control points of a clamped uniform degree-``d`` B-spline
(columns of ``P``, ``2 x n``) to its ``nbar = (n - d) d + 1`` Bézier points. ``A(d, n)`` is
banded: interval ``j`` (0-based) uses only the block ``A(d, n, j)`` (``(d + 1) x (d + 1)``;
row ``r`` = B-spline point ``j + r``, column ``k`` = Bézier point ``j d + k``). This module
works with the stacked blocks, shape ``(n - d, d + 1, d + 1)``.

Computation (exact closed form, vectorised): the Bézier points of interval ``[u_a, u_b]`` are
the blossom values ``f(u_a^(d-k), u_b^k)``, ``k = 0..d``, evaluated by de Boor's scheme with
``d`` different arguments. With uniform clamped knots only the ``d - 1`` intervals at each
end see the clamped knots; all the others share one block, so at most ``2 d - 1`` blocks are
computed and the rest is a broadcast, so the cost hardly depends on ``n``.

Bank (Remark 1, Section V-C): ``A(d, n)`` for ``d = 2..5`` and ``n = d + 1..66`` (250
matrices) ship in ``polytope_planner/path/conversion_data/A_d<d>.npz`` (written by
``scripts/save_conversion_matrix.py``). A ``(d, n)`` outside the bank is computed on demand
and saved to the user cache directory (never to the installed package): ``$POLYTOPE_PLANNER_CACHE``
if set, else ``$XDG_CACHE_HOME/polytope_planner``, else ``~/.cache/polytope_planner``. Cache
writes are atomic (a temporary file in the same directory, then :func:`os.replace`), so
concurrent planners never see a partial file; an unreadable or wrong cache file is recomputed
and replaced. An in-memory LRU sits in front of both.

>>> conversion_blocks(2, 4)[0].tolist()
[[1.0, 0.0, 0.0], [0.0, 1.0, 0.5], [0.0, 0.0, 0.5]]
"""

import logging
import os
import tempfile
import threading
from collections import OrderedDict
from typing import Dict, Optional, Tuple

import numpy as np

from .. import options
from .bspline import validate_count

__all__ = [
    "BANK_DEGREES",
    "BANK_MAX_N",
    "compute_conversion_blocks",
    "conversion_blocks",
    "conversion_matrix",
    "conversion_matrix_sparse",
    "blocks_to_dense",
    "to_bezier",
    "bank_path",
    "cache_dir",
    "load_bank",
    "save_bank",
    "clear_memory_cache",
    "conversion_source",
]

_log = logging.getLogger(__name__)

#: degrees and largest n shipped in conversion_data/
BANK_DEGREES = (2, 3, 4, 5)
BANK_MAX_N = 66

_DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "conversion_data")
_BANK_FORMAT = "polytope_planner.conversion_bank"
_BANK_VERSION = 1


# --------------------------------------------------------------------------- closed form
def _blossom_blocks(d: int, m: int, intervals: np.ndarray) -> np.ndarray:
    """Blocks of the given 0-based intervals of a clamped uniform spline with ``m`` intervals.

    Knots in integer units (``xi[k] = clip(k - d, 0, m)``) keep every ratio exact.
    """
    ni = intervals.size
    knots = np.clip(np.arange(m + 2 * d + 1) - d, 0, m).astype(float)
    ua = intervals.astype(float)  # interval [i, i + 1] in knot units
    ub = ua + 1.0
    # C[i, k, l, c]: coefficient of B-spline point (i + c) in de Boor point l for Bezier k
    C = np.zeros((ni, d + 1, d + 1, d + 1))
    C[:, :, np.arange(d + 1), np.arange(d + 1)] = 1.0
    k = np.arange(d + 1)
    for r in range(1, d + 1):
        # argument v_r of Bezier point k: u_a for r <= d - k, else u_b
        v = np.where(r <= d - k[None, :], ua[:, None], ub[:, None])  # (I, d + 1)
        p = intervals[:, None] + np.arange(r, d + 1)[None, :]  # global points, (I, d + 1 - r)
        lo = knots[p]
        hi = knots[p + d + 1 - r]
        alpha = (v[:, :, None] - lo[:, None, :]) / (hi - lo)[:, None, :]  # (I, K, L)
        a = alpha[..., None]
        C[:, :, r:, :] = (1.0 - a) * C[:, :, r - 1 : d, :] + a * C[:, :, r:, :]
    # block[i][c, k] = C[i, k, d, c]
    return np.ascontiguousarray(C[:, :, d, :].transpose(0, 2, 1))


def compute_conversion_blocks(d: int, n: int) -> np.ndarray:
    """``A(d, n)`` as stacked blocks ``(n - d, d + 1, d + 1)``, computed from scratch.

    >>> compute_conversion_blocks(3, 4)[0].tolist() == np.eye(4).tolist()
    True
    """
    d = options.degree(d)
    n = validate_count(n, d)
    m = n - d
    # intervals touching the clamped knots, plus one interior representative
    special = np.unique(np.concatenate([np.arange(min(d - 1, m)), np.arange(max(0, m - d + 1), m)]))
    interior = d - 1 if d - 1 <= m - d else None
    todo = special if interior is None else np.union1d(special, [interior])
    blocks_small = _blossom_blocks(d, m, todo.astype(np.int64))
    if interior is None:
        out = blocks_small
    else:
        out = np.empty((m, d + 1, d + 1))
        out[:] = blocks_small[int(np.searchsorted(todo, interior))]
        out[special] = blocks_small[np.searchsorted(todo, special)]
    # exact zeros/ones where round-off left noise (all entries are small rationals)
    out[np.abs(out) < 1e-15] = 0.0
    return out


def blocks_to_dense(blocks: np.ndarray) -> np.ndarray:
    """Dense ``A(d, n)`` (``n x nbar``) from its stacked blocks."""
    m, dp1, _ = blocks.shape
    d = dp1 - 1
    A = np.zeros((m + d, m * d + 1))
    rows, cols, keep = _sparse_indices(m, d)
    A[rows, cols] = blocks[keep]
    return A


def _sparse_indices(m: int, d: int):
    j = np.arange(m)[:, None, None]
    r = np.arange(d + 1)[None, :, None]
    k = np.arange(d + 1)[None, None, :]
    rows = np.broadcast_to(j + r, (m, d + 1, d + 1))
    cols = np.broadcast_to(j * d + k, (m, d + 1, d + 1))
    keep = np.broadcast_to((k > 0) | (j == 0), (m, d + 1, d + 1))
    return rows[keep], cols[keep], keep


def conversion_matrix_sparse(d: int, n: int):
    """``A(d, n)`` as a ``scipy.sparse.csc_matrix`` (``n x nbar``)."""
    import scipy.sparse as sp

    blocks = conversion_blocks(d, n)
    m = blocks.shape[0]
    rows, cols, keep = _sparse_indices(m, d)
    return sp.csc_matrix((blocks[keep], (rows, cols)), shape=(n, m * d + 1))


def conversion_matrix(d: int, n: int) -> np.ndarray:
    """Dense ``A(d, n)`` (``n x nbar``): ``Pbar = P A`` with ``P`` the ``2 x n`` points.

    >>> conversion_matrix(2, 3).tolist() == np.eye(3).tolist()
    True
    """
    return blocks_to_dense(conversion_blocks(d, n))


def to_bezier(control_points, d: int) -> np.ndarray:
    """Stacked Bézier points ``(nbar, k)`` of the B-spline with ``(n, k)`` control points."""
    P = np.asarray(control_points, dtype=float)
    n = P.shape[0]
    blocks = conversion_blocks(d, n)
    m = blocks.shape[0]
    idx = np.arange(m)[:, None] + np.arange(d + 1)[None, :]
    seg = np.einsum("jrk,jrc->jkc", blocks, P[idx])  # (m, d + 1, k)
    return np.concatenate([seg[:, :-1, :].reshape(m * d, -1), seg[-1:, -1, :]], axis=0)


# --------------------------------------------------------------------------- bank + cache
def bank_path(d: int, directory: Optional[str] = None) -> str:
    """File of the shipped bank of degree ``d`` (``conversion_data/A_d<d>.npz``)."""
    return os.path.join(directory or _DATA_DIR, "A_d%d.npz" % d)


def cache_dir() -> str:
    """User cache directory for on-demand matrices (see the module docstring)."""
    env = os.environ.get("POLYTOPE_PLANNER_CACHE")
    if env:
        return env
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = xdg if xdg else os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "polytope_planner")


def _cache_file(d: int, n: int) -> str:
    return os.path.join(cache_dir(), "A_d%d_n%d.npz" % (d, n))


def save_bank(d: int, n_values, directory: Optional[str] = None) -> str:
    """Write the bank file of degree ``d`` for the given ``n`` values (atomically)."""
    d = options.degree(d)
    n_values = np.array(sorted({validate_count(int(v), d) for v in n_values}), dtype=np.int64)
    blocks = [compute_conversion_blocks(d, int(n)) for n in n_values]
    offsets = np.concatenate([[0], np.cumsum([b.shape[0] for b in blocks])]).astype(np.int64)
    path = bank_path(d, directory)
    _atomic_savez(
        path,
        format=np.array(_BANK_FORMAT),
        version=np.array(_BANK_VERSION),
        degree=np.array(d),
        n_values=n_values,
        offsets=offsets,
        blocks=np.concatenate(blocks, axis=0),
    )
    return path


_bank_lock = threading.Lock()
_banks: Dict[Tuple[str, int], Optional[Dict[int, np.ndarray]]] = {}


def load_bank(d: int, directory: Optional[str] = None) -> Dict[int, np.ndarray]:
    """``{n: blocks}`` of the bank file of degree ``d`` (empty if absent); read once."""
    key = (directory or _DATA_DIR, int(d))
    with _bank_lock:
        if key in _banks:
            return _banks[key] or {}
        out: Dict[int, np.ndarray] = {}
        path = bank_path(d, directory)
        if os.path.exists(path):
            try:
                with np.load(path, allow_pickle=False) as z:
                    if str(z["format"]) != _BANK_FORMAT or int(z["degree"]) != d:
                        raise ValueError("not a degree-%d conversion bank" % d)
                    nv, off, blocks = z["n_values"], z["offsets"], z["blocks"]
                for k, n in enumerate(nv):
                    b = blocks[off[k] : off[k + 1]]
                    if b.shape != (int(n) - d, d + 1, d + 1):
                        raise ValueError("bad block shape for n=%d" % n)
                    b.setflags(write=False)
                    out[int(n)] = b
            except (OSError, KeyError, ValueError) as exc:
                _log.warning("ignoring unreadable conversion bank %s: %s", path, exc)
                out = {}
        _banks[key] = out
        return out


def _atomic_savez(path: str, **arrays) -> None:
    directory = os.path.dirname(path)
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=directory)
    try:
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; the bank must be world-readable
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _read_cache(d: int, n: int) -> Optional[np.ndarray]:
    path = _cache_file(d, n)
    try:
        with np.load(path, allow_pickle=False) as z:
            b = z["blocks"]
            if int(z["degree"]) != d or int(z["n"]) != n or b.shape != (n - d, d + 1, d + 1):
                raise ValueError("wrong content")
        if not np.all(np.isfinite(b)):
            raise ValueError("non-finite values")
        return b
    except FileNotFoundError:
        return None
    except Exception as exc:  # truncated zip (BadZipFile), wrong keys, bad header, ...
        _log.warning("recomputing conversion matrix: bad cache file %s (%s)", path, exc)
        return None


def _write_cache(d: int, n: int, blocks: np.ndarray) -> bool:
    try:
        _atomic_savez(_cache_file(d, n), degree=np.array(d), n=np.array(n), blocks=blocks)
        return True
    except OSError as exc:  # read-only home, full disk: the matrix is still returned
        _log.warning("cannot write conversion cache %s: %s", _cache_file(d, n), exc)
        return False


_LRU_SIZE = 128
_lru: "OrderedDict[Tuple[int, int, str], Tuple[np.ndarray, str]]" = OrderedDict()
_lru_lock = threading.Lock()


def clear_memory_cache() -> None:
    """Forget the in-memory LRU and the loaded bank files (tests, cache dir changes)."""
    with _lru_lock:
        _lru.clear()
    with _bank_lock:
        _banks.clear()


def _lookup(d: int, n: int) -> Tuple[np.ndarray, str]:
    key = (d, n, cache_dir())
    with _lru_lock:
        hit = _lru.get(key)
        if hit is not None:
            _lru.move_to_end(key)
            return hit
    source = "bank"
    blocks = load_bank(d).get(n) if d in BANK_DEGREES else None
    if blocks is None:
        source = "cache"
        blocks = _read_cache(d, n)
        if blocks is None:
            blocks = compute_conversion_blocks(d, n)
            source = "computed"
            _write_cache(d, n, blocks)
        blocks.setflags(write=False)
    with _lru_lock:
        _lru[key] = (blocks, source)
        while len(_lru) > _LRU_SIZE:
            _lru.popitem(last=False)
    return blocks, source


def conversion_blocks(d: int, n: int) -> np.ndarray:
    """``A(d, n)`` blocks (read-only): LRU, then the shipped bank, then the user cache, then
    computed and added to the user cache."""
    d = options.degree(d)
    n = validate_count(n, d)
    return _lookup(d, n)[0]


def conversion_source(d: int, n: int) -> str:
    """Where :func:`conversion_blocks` found ``A(d, n)`` the first time this process asked:
    ``"bank"``, ``"cache"`` or ``"computed"``."""
    d = options.degree(d)
    n = validate_count(n, d)
    return _lookup(d, n)[1]
