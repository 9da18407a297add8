"""The file form of a search's cover tree: a bisection tree of the whole domain, stored compactly.

The solver records what it did to every box (:class:`intervalcdpr.solver.CoverTree`, one per chunk
of a run). This module turns those records into one tree over the search domain and back, so
that a checker that trusts nothing of the solver can rebuild every box of the search from the
domain alone and re-prove each node's claim (``certify/dgp_checker.py``).

The tree, in preorder (a node, then its left subtree, then its right one):

* ``codes``: one byte per node, a :class:`~intervalcdpr.solver.Node` value (OPEN 0, SPLIT 1,
  EMPTY 2, COVERED 3, KEMPTY 4, ROOT 5, SETTLED 6, UNDECIDED 7); a SPLIT node has two children;
* a node's box ``B`` is the domain (the root) or its parent's contracted box ``C`` cut in two: the
  left child has ``x_var <= cut``, the right one ``x_var >= cut``; the box itself is never stored;
* ``C ⊆ B``, the box a SPLIT node was contracted to, quantized outward: each bound a multiple of
  1/QUANTUM of ``B``'s width (one byte per bound; :func:`quantized_box`), so the checker's ``C``
  contains the solver's; the leaves COVERED, KEMPTY, ROOT, SETTLED, UNDECIDED carry the solver's
  box exactly (``leaf_boxes``, float64); ``C = B`` for the others. With the cuts exact, every box
  the checker rebuilds contains the solver's box for the node, and the difference lies in what an
  ancestor's contraction removed;
* SPLIT nodes: ``var`` (one byte) and ``cut``, the solver's cut exactly, stored as its bits XOR
  those of ``lo + SPLIT_RATIO (hi - lo)`` on ``C``;
* COVERED and SETTLED nodes: ``aux``, the index of a uniqueness box in a list kept beside the tree.

Each stream is a byte string, xz-compressed (:mod:`lzma`) and base85-encoded (``tree.encoding``
2, :data:`ENCODING`): ``codes`` and ``var`` one byte per node, ``cut`` the XOR words big-endian
(8 bytes per SPLIT node: a cut equal to the default is 8 zero bytes, a close one starts with
zero bytes), ``contracted`` a bit mask per SPLIT node of its 2d quantized bounds that are not 0
(in the order lo_0, hi_0, lo_1, ..., padded to whole bytes) followed by those bounds, column by
column, ``leaf_boxes`` float64 rows ``(lo, hi)`` and ``aux`` int32, little-endian. Encoding 1
(no ``encoding`` field: the files written before) is read too: zlib and base64, the cuts as 8
byte planes, the contractions as 2d rows of one byte per SPLIT node. The layout changes the
bytes, never a value: both decode to the same arrays, so the checker rebuilds the same boxes and
proves the same claims. Decoding checks every length and rejects anything not canonical (a
padding bit set, a stored zero bound, data after a stream) with a
:class:`~intervalcdpr.certificate.CertificateError` naming the field (a malformed file); codes that
are not one complete tree (cut, or nodes after its end) raise a plain ValueError (a tampered
cover: a claim that fails). Both are ValueErrors.
"""
from __future__ import annotations

import base64
import lzma
import zlib

import numpy as np

from intervalcdpr.certificate import CertificateError

__all__ = ["OPEN", "SPLIT", "EMPTY", "COVERED", "KEMPTY", "ROOT", "SETTLED", "UNDECIDED", "WITH_BOX", "WITH_AUX",
           "SPLIT_RATIO", "ENCODING", "ENCODINGS", "encode_cover", "pack_tree", "decode_cover", "rebuild_boxes",
           "merge_empty_subtrees"]

OPEN, SPLIT, EMPTY, COVERED, KEMPTY, ROOT, SETTLED, UNDECIDED = range(8)
#: the codes of the nodes that carry a contracted box ``C`` (the others: ``C = B`` or none)
WITH_BOX = (SPLIT, COVERED, KEMPTY, ROOT, SETTLED, UNDECIDED)
#: the codes of the nodes that carry an ``aux`` index
WITH_AUX = (COVERED, SETTLED)
#: the cut the solver makes (:data:`intervalcdpr.solver.SPLIT_RATIO`); cuts are stored relative to it
SPLIT_RATIO = 0.4921875
#: the most nodes a tree may have (a bound on what a file makes a checker allocate)
MAX_NODES = 50_000_000


#: the encoding of the streams this module writes, and those it reads (module docstring)
ENCODING = 2
ENCODINGS = (1, 2)
#: the most memory an xz stream of a file may make the reader allocate (its dictionary); the
#: writer's dictionaries are at most 64 MiB
_XZ_MEMLIMIT = 1 << 27


def _pack(raw: bytes) -> str:
    """``raw`` xz-compressed (LZMA2 at preset 9e, a dictionary no larger than the data needs) and
    base85-encoded (whose alphabet has neither quote nor backslash: JSON stores it as is)."""
    dict_size = int(min(1 << 26, max(1 << 16, len(raw))))
    filters = [{"id": lzma.FILTER_LZMA2, "preset": 9 | lzma.PRESET_EXTREME, "dict_size": dict_size}]
    return base64.b85encode(lzma.compress(raw, format=lzma.FORMAT_XZ, check=lzma.CHECK_CRC32,
                                          filters=filters)).decode("ascii")


def _unpack_bytes(text, encoding: int, size: int, where: str, exact: bool = True) -> bytes:
    """The bytes of a stream of the given encoding: exactly ``size`` of them (``exact``) or at most
    ``size``. CertificateError naming ``where`` if the text is not one such stream."""
    if not isinstance(text, str):
        raise CertificateError(f"{where}: expected {'base64' if encoding == 1 else 'base85'} text")
    try:
        if encoding == 1:
            dec = zlib.decompressobj()
            raw = dec.decompress(base64.b64decode(text, validate=True), size + 1)
            complete = dec.eof and not dec.unused_data
        else:
            dec = lzma.LZMADecompressor(format=lzma.FORMAT_XZ, memlimit=_XZ_MEMLIMIT)
            raw = dec.decompress(base64.b85decode(text), size + 1)
            complete = dec.eof and not dec.unused_data
    except (ValueError, zlib.error, lzma.LZMAError, EOFError) as exc:
        kind = "zlib-compressed base64" if encoding == 1 else "xz-compressed base85"
        raise CertificateError(f"{where}: not {kind} ({exc.__class__.__name__})") from None
    if len(raw) > size or (exact and len(raw) != size):
        raise CertificateError(f"{where}: expected {size} bytes")
    if encoding == 2 and not complete:
        # encoding 1 files were written without this check; they are read as they always were
        raise CertificateError(f"{where}: the xz stream is cut or followed by other data")
    return raw


def _unpack(text, dtype, n: int, where: str, encoding: int = 2) -> np.ndarray:
    """``n`` values of ``dtype`` from a stream (:func:`_unpack_bytes`)."""
    raw = _unpack_bytes(text, encoding, n * np.dtype(dtype).itemsize, where)
    return np.frombuffer(raw, dtype=dtype).copy()


def _contraction_bytes(q: np.ndarray) -> bytes:
    """The ``contracted`` stream of encoding 2 from the quantized bounds ``q`` (ns, 2d; columns
    lo_0..lo_{d-1}, hi_0..hi_{d-1}): per node a bit mask of the bounds that are not 0 (order lo_0,
    hi_0, lo_1, ...), then the bounds that are not 0, column by column. Most bounds are 0 (the
    solver did not contract that face): their byte goes, a bit is left."""
    ns, d2 = q.shape
    pairs = np.ascontiguousarray(q, dtype=np.uint8).reshape(ns, 2, d2 // 2).transpose(0, 2, 1).reshape(ns, d2)
    mask = np.packbits(pairs > 0, axis=1)
    return mask.tobytes() + pairs.T[pairs.T > 0].tobytes()


def _contraction_from_bytes(raw: bytes, ns: int, d: int, where: str) -> np.ndarray:
    """The inverse of :func:`_contraction_bytes`: ``q`` (ns, 2d) as uint8. CertificateError if the mask
    has a padding bit set, a stored bound is 0 or the count of bounds is not the mask's."""
    width = (2 * d + 7) // 8
    if len(raw) < ns * width:
        raise CertificateError(f"{where}: expected a mask of {ns * width} bytes")
    bits = np.unpackbits(np.frombuffer(raw[:ns * width], dtype=np.uint8).reshape(ns, width), axis=1)
    if bits[:, 2 * d:].any():
        raise CertificateError(f"{where}: a padding bit of the mask is set")
    nonzero = bits[:, :2 * d].astype(bool)
    values = np.frombuffer(raw[ns * width:], dtype=np.uint8)
    if len(values) != int(nonzero.sum()):
        raise CertificateError(f"{where}: the mask marks {int(nonzero.sum())} bounds, the stream holds {len(values)}")
    if np.any(values == 0):
        raise CertificateError(f"{where}: a stored bound is 0 (the mask marks it contracted)")
    pairs = np.zeros((2 * d, ns), dtype=np.uint8)
    pairs[nonzero.T] = values
    pairs = pairs.T
    return np.concatenate([pairs[:, 0::2], pairs[:, 1::2]], axis=1)


#: contracted bounds and cuts are stored as multiples of 1/QUANTUM of the box's width
QUANTUM = 256


def quantized_box(blo: np.ndarray, bhi: np.ndarray, qlo: np.ndarray, qhi: np.ndarray):
    """The box ``C'`` of the quantized bounds ``(qlo, qhi)`` (integers in [0, QUANTUM - 1]) inside the
    box ``[blo, bhi]``: ``lo + qlo w / QUANTUM`` and ``hi - qhi w / QUANTUM`` (w = hi - lo, float
    arithmetic, clipped to the box). Writer and checker compute it with the same IEEE operations,
    so they get the same floats; its soundness never rests on that rounding (the checker proves
    its claims on the boxes it computes)."""
    w = bhi - blo
    lo = np.minimum(np.maximum(blo + (qlo / QUANTUM) * w, blo), bhi)
    hi = np.maximum(np.minimum(bhi - (qhi / QUANTUM) * w, bhi), lo)
    return lo, hi


def _default_cut(clo: np.ndarray, chi: np.ndarray) -> np.ndarray:
    """``lo + SPLIT_RATIO (hi - lo)``: what cuts are stored relative to (their bits XOR its bits)."""
    with np.errstate(all="ignore"):
        return clo + SPLIT_RATIO * (chi - clo)


def _bits(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype="<f8").view("<u8")


def _unshuffle(planes: np.ndarray) -> np.ndarray:
    """uint64 words from their 8 byte planes (the cuts of encoding 1)."""
    return planes.reshape(8, -1).T.copy().view("<u8").reshape(-1)


def _quantize_outward(blo, bhi, clo, chi):
    """The largest quantized bounds whose box contains ``[clo, chi]`` (and lies in ``[blo, bhi]``)."""
    w = bhi - blo
    with np.errstate(all="ignore"):
        qlo = np.clip(np.floor((clo - blo) / w * QUANTUM), 0, QUANTUM - 1)
        qhi = np.clip(np.floor((bhi - chi) / w * QUANTUM), 0, QUANTUM - 1)
    qlo = np.where(np.isfinite(qlo) & (w > 0), qlo, 0)
    qhi = np.where(np.isfinite(qhi) & (w > 0), qhi, 0)
    for _ in range(3):      # float rounding of the formula: step back until the box contains C
        lo, hi = quantized_box(blo, bhi, qlo, qhi)
        qlo = np.where((lo > clo) & (qlo > 0), qlo - 1, qlo)
        qhi = np.where((hi < chi) & (qhi > 0), qhi - 1, qhi)
    lo, hi = quantized_box(blo, bhi, qlo, qhi)
    bad = (lo > clo) | (hi < chi)
    qlo[bad], qhi[bad] = 0, 0
    return qlo.astype(np.uint8), qhi.astype(np.uint8)


# ----------------------------------------------------------------------------
# writing: the chunks' trees stitched into one preorder tree over the domain
# ----------------------------------------------------------------------------

def _inside(lo, hi, blo, bhi) -> bool:
    return bool(np.all(blo <= lo) and np.all(hi <= bhi))


def _maximal(cands: list, roots: dict) -> list:
    """The candidates whose root box lies in no other candidate's (ties: the first)."""
    out = []
    for k, c in enumerate(cands):
        lo, hi = roots[c]
        if not any(j != k and _inside(lo, hi, *roots[o]) and (j < k or not _inside(*roots[o], lo, hi))
                   for j, o in enumerate(cands)):
            out.append(c)
    return out


def _checker_boxes(tr, roots: dict[int, tuple]) -> dict:
    """The checker's boxes of the nodes of the solver's chunk tree ``tr`` under the roots ``roots``
    (``{root: (lo, hi)}``, the checker's boxes of those roots), level by level: per node its box
    ``blo``/``bhi``; per SPLIT node the quantized contraction ``q`` (2d) and cut ``k``; per boxed
    leaf its box clipped to the checker's (``code`` EMPTY where nothing is left)."""
    n, d = len(tr.code), tr.roots_lo.shape[1]
    blo, bhi = np.full((n, d), np.nan), np.full((n, d), np.nan)
    q = np.zeros((n, 2 * d), dtype=np.uint8)
    k = np.zeros(n, dtype="<u8")
    code = tr.code.astype(np.uint8).copy()
    level = np.array(sorted(roots), dtype=np.int64)
    if level.size:
        blo[level] = np.array([roots[r][0] for r in level])
        bhi[level] = np.array([roots[r][1] for r in level])
    while level.size:
        c = code[level]
        s = level[c == SPLIT]
        if s.size:
            clo = np.minimum(np.maximum(tr.clo[s], blo[s]), bhi[s])
            chi = np.maximum(np.minimum(tr.chi[s], bhi[s]), clo)
            qlo, qhi = _quantize_outward(blo[s], bhi[s], clo, chi)
            q[s] = np.concatenate([qlo, qhi], axis=1)
            xlo, xhi = quantized_box(blo[s], bhi[s], qlo.astype(float), qhi.astype(float))
            v = tr.var[s].astype(np.int64)
            rows = np.arange(len(s))
            a, b = xlo[rows, v], xhi[rows, v]
            # the solver's cut, exactly: then every box of the checker holds the solver's, and the
            # difference lies in what an ancestor's contraction removed (no zero there)
            at = tr.cut[s]
            k[s] = _bits(at) ^ _bits(_default_cut(a, b))
            L, R = tr.left[s], tr.right[s]
            blo[L], bhi[L], blo[R], bhi[R] = xlo, xhi, xlo, xhi
            bhi[L, v] = at
            blo[R, v] = at
            level = np.concatenate([L, R])
        else:
            level = level[:0]
    boxed = np.flatnonzero(np.isin(code, WITH_BOX) & (code != SPLIT) & np.isfinite(blo[:, 0]))
    # a leaf's box is the solver's, unclipped: its claim (one zero in it, inside a uniqueness box)
    # is about that box; the checker proves B ∖ C on its own box (C clipped to it)
    lo, hi = tr.clo[boxed], tr.chi[boxed]
    code[boxed[np.any(np.maximum(lo, blo[boxed]) > np.minimum(hi, bhi[boxed]), axis=1)]] = EMPTY
    llo, lhi = np.full((n, d), np.nan), np.full((n, d), np.nan)
    llo[boxed], lhi[boxed] = lo, hi
    return {"blo": blo, "bhi": bhi, "q": q, "k": k, "code": code, "leaf_lo": llo, "leaf_hi": lhi}


def encode_cover(domain_lo: np.ndarray, domain_hi: np.ndarray, trees: list,
                 aux_map: list[np.ndarray], merge_height: int = 0) -> tuple[dict, dict]:
    """One preorder tree over the box ``[domain_lo, domain_hi]`` from the solver's chunk
    ``trees`` (:class:`~intervalcdpr.solver.CoverTree`, in the chunks' order; their roots
    partition the domain, a chunk's OPEN leaves are continued by later chunks' roots inside them).
    ``aux_map[t][a]`` is the index, in the certificate's list of uniqueness boxes, of aux box
    ``a`` of tree ``t``.

    Returns ``(tree, counts)``: the JSON form (module docstring) and the node count per code.
    The boxes are the checker's (quantized contractions, the solver's cuts rounded to the
    quantum), followed alongside the solver's own. Where the chunks' roots do not tile a box, it
    is cut (SPLIT without contraction) along a face that separates them; a part no chunk covered
    is an OPEN leaf. ``merge_height`` > 0: all-EMPTY subtrees up to that height are stored as one
    EMPTY leaf (:func:`merge_empty_subtrees`: smaller files, more work for the checker)."""
    d = len(domain_lo)
    unused = {(t, r): (tr.roots_lo[r], tr.roots_hi[r]) for t, tr in enumerate(trees) for r in range(len(tr.roots_lo))}
    # the roots as arrays, for the lookups: with work sharing a search has thousands of chunk roots
    # and as many OPEN leaves to continue, so a scan of `unused` per leaf is quadratic
    keys = list(unused)
    slot = {key: m for m, key in enumerate(keys)}
    roots_lo = np.array([unused[key][0] for key in keys], float).reshape(len(keys), d)
    roots_hi = np.array([unused[key][1] for key in keys], float).reshape(len(keys), d)
    alive = np.ones(len(keys), bool)
    exact: dict = {}            # a root's box as bytes -> its first slot (the usual continuation)
    for m in range(len(keys) - 1, -1, -1):
        exact[roots_lo[m].tobytes() + roots_hi[m].tobytes()] = m
    root_box: list[dict] = [{} for _ in trees]     # the checker's boxes of the chunks' roots
    synthetic: list = []        # SPLIT nodes of the stitching: (var, k, left ref, right ref)
    open_ref: dict = {}         # (t, i) of an OPEN node -> what continues it

    def fill(slo, shi, blo, bhi):
        """The reference of what covers the solver box [slo, shi] (the checker's [blo, bhi])."""
        m = exact.get(np.asarray(slo, float).tobytes() + np.asarray(shi, float).tobytes())
        if m is not None and alive[m]:
            # a root with this very box lies inside it and no other root inside it can hold it
            # (roots partition the domain), so it is what the scan below would pick
            cands = [keys[m]]
        else:
            hit = np.flatnonzero(alive & np.all(roots_lo >= slo, axis=1) & np.all(roots_hi <= shi, axis=1))
            cands = _maximal([keys[m] for m in hit], unused)
        for key in cands:
            if np.array_equal(unused[key][0], slo) and np.array_equal(unused[key][1], shi):
                del unused[key]
                alive[slot[key]] = False
                root_box[key[0]][key[1]] = (blo, bhi)
                return ("tree", key[0], key[1])
        for j in range(d):
            for key in cands:
                at = unused[key][0][j]
                if slo[j] < at < shi[j] and all(unused[o][1][j] <= at or unused[o][0][j] >= at for o in cands):
                    kk = int((_bits(np.array([at])) ^ _bits(_default_cut(blo[j:j + 1], bhi[j:j + 1])))[0])
                    c = at
                    sl_hi, sr_lo, l_hi, r_lo = shi.copy(), slo.copy(), bhi.copy(), blo.copy()
                    sl_hi[j], sr_lo[j], l_hi[j], r_lo[j] = at, at, c, c
                    idx = len(synthetic)
                    synthetic.append([j, kk, None, None])
                    synthetic[idx][2] = fill(slo, sl_hi, blo, l_hi)
                    synthetic[idx][3] = fill(sr_lo, shi, r_lo, bhi)
                    return ("syn", idx)
        return ("open",)

    dlo, dhi = np.asarray(domain_lo, float), np.asarray(domain_hi, float)
    top = fill(dlo, dhi, dlo, dhi)
    info = []
    for t, tr in enumerate(trees):      # a chunk's continuations come after it in the chunks' order
        b = _checker_boxes(tr, root_box[t])
        info.append(b)
        for k, i in enumerate(tr.open_ids):
            i = int(i)
            if np.isfinite(b["blo"][i, 0]):
                open_ref[(t, i)] = fill(tr.open_lo[k], tr.open_hi[k], b["blo"][i], b["bhi"][i])
    codes, var, kcut, qs, leafbox, aux = [], [], [], [], [], []
    zero_q = bytes(2 * d)
    stack = [top]
    while stack:
        ref = stack.pop()
        if ref[0] == "open":
            codes.append(OPEN)
        elif ref[0] == "syn":
            j, kk, left, right = synthetic[ref[1]]
            codes.append(SPLIT)
            var.append(j)
            kcut.append(kk)
            qs.append(zero_q)
            stack.append(right)
            stack.append(left)
        else:
            _, t, i = ref
            tr, b = trees[t], info[t]
            code = int(b["code"][i])
            if code == OPEN:
                stack.append(open_ref.get((t, i), ("open",)))
            elif code == SPLIT:
                codes.append(SPLIT)
                var.append(int(tr.var[i]))
                kcut.append(int(b["k"][i]))
                qs.append(b["q"][i].tobytes())
                stack.append(("tree", t, int(tr.right[i])))
                stack.append(("tree", t, int(tr.left[i])))
            else:
                codes.append(code)
                if code in WITH_BOX:
                    leafbox.append((b["leaf_lo"][i], b["leaf_hi"][i]))
                if code in WITH_AUX:
                    aux.append(int(aux_map[t][tr.aux[i]]))
    codes_a = np.array(codes, dtype=np.uint8)
    q = np.frombuffer(b"".join(qs), dtype=np.uint8).reshape(-1, 2 * d)
    if merge_height > 0:
        codes_a, keep = merge_empty_subtrees(codes_a, merge_height)
        var, kcut, q = [var[k] for k in keep], [kcut[k] for k in keep], q[keep]
    lb = np.array([np.concatenate(x) for x in leafbox], dtype="<f8").reshape(-1, 2 * d)
    tree = pack_tree({"codes": codes_a, "var": np.array(var, dtype=np.int64), "cut": np.array(kcut, dtype="<u8"),
                      "q": q, "leaf_lo": lb[:, :d], "leaf_hi": lb[:, d:], "aux": np.array(aux, dtype=np.int64)})
    counts = {name: int(np.sum(codes_a == c)) for c, name in enumerate(NAMES)}
    return tree, counts


def pack_tree(t: dict) -> dict:
    """The JSON form (encoding :data:`ENCODING`) of a tree's arrays, as :func:`decode_cover`
    returns them: ``codes`` (n,), per SPLIT node ``var``, ``cut`` (the XOR words) and ``q`` (2d
    quanta), per boxed leaf ``leaf_lo``/``leaf_hi``, per COVERED or SETTLED node ``aux``.
    ``decode_cover(pack_tree(t), d)`` gives those arrays back. The arrays are not checked
    against each other (a test may pack a tampered tree): decoding checks them."""
    codes = np.asarray(t["codes"], dtype=np.uint8)
    boxes = np.concatenate([np.asarray(t["leaf_lo"], "<f8"), np.asarray(t["leaf_hi"], "<f8")], axis=1)
    return {"nodes": int(len(codes)), "encoding": ENCODING, "codes": _pack(codes.tobytes()),
            "var": _pack(np.asarray(t["var"]).astype(np.uint8).tobytes()),
            "cut": _pack(np.asarray(t["cut"], dtype="<u8").astype(">u8").tobytes()),
            "contracted": _pack(_contraction_bytes(np.asarray(t["q"]).astype(np.uint8))),
            "leaf_boxes": _pack(np.ascontiguousarray(boxes).tobytes()),
            "aux": _pack(np.asarray(t["aux"]).astype("<i4").tobytes())}


def merge_empty_subtrees(codes: np.ndarray, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The preorder tree ``codes`` with every subtree of height at most ``height`` whose leaves are
    all EMPTY replaced by one EMPTY leaf (its box the subtree's root box), and the indices, among
    the SPLIT nodes, of those kept (their var, cut and contraction stay; the merged ones go).

    Why: such a subtree is a bisection the solver used to empty a box; the checker proves the box
    empty on its own (projection, centred form, its own bisection) instead of proving the removed
    slabs of every node (up to 2d each) and every leaf: fewer bytes. Measured on Berti ex. 1
    (docs/certificates.md): height 1 gives 0.59 MB instead of 1.01 MB, height 2 0.39 MB, but the
    checker's own bisection then tests more boxes (verify 1.6x, 2.6x the CPU). The cover is unchanged (the leaf's box is the region the subtree covered); only the checker's
    proof of it differs, and if it cannot prove it the check fails: soundness never rests on it."""
    n = len(codes)
    cl = codes.tolist()
    sz = [1] * n
    pu = [0 if c == EMPTY else -1 for c in cl]       # height of an all-EMPTY subtree, or -1
    for i in range(n - 1, -1, -1):
        if cl[i] == SPLIT:
            a = i + 1
            b = a + sz[a]
            sz[i] = 1 + sz[a] + sz[b]
            pu[i] = 1 + max(pu[a], pu[b]) if pu[a] >= 0 and pu[b] >= 0 else -1
    out, keep = [], []
    i = 0
    split_rank = np.cumsum(codes == SPLIT) - (codes == SPLIT)      # rank of node i among SPLIT nodes
    while i < n:
        if cl[i] == SPLIT and 0 <= pu[i] <= height:
            out.append(EMPTY)
            i += sz[i]
            continue
        out.append(cl[i])
        if cl[i] == SPLIT:
            keep.append(int(split_rank[i]))
        i += 1
    return np.array(out, dtype=np.uint8), np.array(keep, dtype=np.int64)


#: the node codes' names (reports)
NAMES = ("open", "split", "empty", "covered", "krawczyk_empty", "root", "settled", "undecided")


# ----------------------------------------------------------------------------
# reading: the boxes of every node, rebuilt from the domain
# ----------------------------------------------------------------------------

def decode_cover(tree: dict, d: int) -> dict:
    """The streams of a tree's JSON form as arrays: ``codes`` (n,), ``parent`` (n,; -1 for the
    root), ``left`` (n,; is the node its parent's left child), ``depth`` (n,), and per SPLIT node
    ``var``, ``cut`` (quanta) and ``q`` (2d quanta), per boxed leaf ``leaf_lo``/``leaf_hi``, per
    COVERED or SETTLED node ``aux``. CertificateError (a ValueError) naming the field if a stream
    is malformed (module docstring), a plain ValueError if the codes are not one complete tree."""
    if not isinstance(tree, dict):
        raise CertificateError("tree: expected a table")
    n = tree.get("nodes")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_NODES:
        raise CertificateError(f"tree.nodes: expected an integer in [1, {MAX_NODES}]")
    enc = tree.get("encoding", 1)
    if isinstance(enc, bool) or enc not in ENCODINGS:
        raise CertificateError(f"tree.encoding: {enc!r} is not supported (this reader reads "
                         f"{', '.join(map(str, ENCODINGS))})")
    codes = _unpack(tree.get("codes"), np.uint8, n, "tree.codes", enc)
    if np.any(codes > UNDECIDED):
        raise CertificateError("tree.codes: unknown node code")
    # the shape: a preorder walk with a stack of the SPLIT nodes whose children are still to come
    parent = np.full(n, -1, dtype=np.int64)
    is_left = np.zeros(n, dtype=bool)
    depth = np.zeros(n, dtype=np.int64)
    stack: list = []      # [node, children seen]
    code_list = codes.tolist()
    plist, llist, dlist = [-1] * n, [False] * n, [0] * n
    for i in range(n):
        if i > 0:
            if not stack:
                raise ValueError("tree.codes: nodes after the end of the tree")
            top = stack[-1]
            plist[i] = top[0]
            llist[i] = top[1] == 0
            dlist[i] = dlist[top[0]] + 1
            top[1] += 1
            if top[1] == 2:
                stack.pop()
        if code_list[i] == SPLIT:
            stack.append([i, 0])
    if stack:
        raise ValueError("tree.codes: the tree is cut (a SPLIT node lacks a child)")
    parent[:], is_left[:], depth[:] = plist, llist, dlist
    ns = int(np.sum(codes == SPLIT))
    var = _unpack(tree.get("var"), np.uint8, ns, "tree.var", enc).astype(np.int64)
    if np.any(var >= d):
        raise CertificateError("tree.var: not a variable index")
    if enc == 1:
        cut = _unshuffle(_unpack(tree.get("cut"), np.uint8, 8 * ns, "tree.cut", enc))
        q = _unpack(tree.get("contracted"), np.uint8, 2 * d * ns, "tree.contracted", enc).reshape(2 * d, ns).T
    else:
        cut = _unpack(tree.get("cut"), ">u8", ns, "tree.cut", enc).astype("<u8")
        raw = _unpack_bytes(tree.get("contracted"), enc, ns * ((2 * d + 7) // 8 + 2 * d), "tree.contracted",
                            exact=False)
        q = _contraction_from_bytes(raw, ns, d, "tree.contracted")
    q = q.astype(float)
    nb = int(np.sum(np.isin(codes, WITH_BOX) & (codes != SPLIT)))
    boxes = _unpack(tree.get("leaf_boxes"), "<f8", 2 * d * nb, "tree.leaf_boxes", enc).reshape(nb, 2 * d)
    if not np.all(np.isfinite(boxes)) or np.any(boxes[:, :d] > boxes[:, d:]):
        raise CertificateError("tree.leaf_boxes: not boxes (NaN, infinite or lo > hi)")
    na = int(np.sum(np.isin(codes, WITH_AUX)))
    aux = _unpack(tree.get("aux"), "<i4", na, "tree.aux", enc).astype(np.int64)
    return {"codes": codes, "parent": parent, "left": is_left, "depth": depth, "var": var, "cut": cut, "q": q,
            "leaf_lo": boxes[:, :d], "leaf_hi": boxes[:, d:], "aux": aux}


def rebuild_boxes(t: dict, domain_lo: np.ndarray, domain_hi: np.ndarray):
    """Every node's box ``B`` and contracted box ``C`` from the domain and the decoded tree ``t``
    (:func:`decode_cover`), level by level (vectorised over the nodes of a level):
    ``(B_lo, B_hi, C_lo, C_hi)``, each (n, d). ``C = B`` for nodes without a contraction; a boxed
    leaf's ``C`` is the stored box, which may stick out of ``B`` (the solver's box for the leaf and
    the checker's differ by the quantization): its claim is about ``C``, and ``B ∖ C`` is what
    the checker must prove empty."""
    codes, parent = t["codes"], t["parent"]
    n, d = len(codes), len(domain_lo)
    Blo, Bhi, Clo, Chi = (np.empty((n, d)) for _ in range(4))
    cutv = np.full(n, np.nan)
    sp = np.flatnonzero(codes == SPLIT)
    rank = np.full(n, -1, dtype=np.int64)
    rank[sp] = np.arange(len(sp))
    boxed = np.flatnonzero(np.isin(codes, WITH_BOX) & (codes != SPLIT))
    brank = np.full(n, -1, dtype=np.int64)
    brank[boxed] = np.arange(len(boxed))
    order = np.argsort(t["depth"], kind="stable")
    levels = np.split(order, np.flatnonzero(np.diff(t["depth"][order])) + 1)
    for level in levels:
        if level[0] == 0:
            Blo[0], Bhi[0] = domain_lo, domain_hi
        else:
            p = parent[level]
            Blo[level], Bhi[level] = Clo[p], Chi[p]
            v = t["var"][rank[p]]
            left = t["left"][level]
            Bhi[level[left], v[left]] = cutv[p[left]]
            Blo[level[~left], v[~left]] = cutv[p[~left]]
        Clo[level], Chi[level] = Blo[level], Bhi[level]
        s = level[codes[level] == SPLIT]
        if s.size:
            r = rank[s]
            qlo, qhi = quantized_box(Blo[s], Bhi[s], t["q"][r, :d], t["q"][r, d:])
            Clo[s], Chi[s] = qlo, qhi
            v = t["var"][r]
            rows = np.arange(len(s))
            cutv[s] = (_bits(_default_cut(qlo[rows, v], qhi[rows, v])) ^ t["cut"][r]).view("<f8")
        b = level[brank[level] >= 0]
        if b.size:
            Clo[b], Chi[b] = t["leaf_lo"][brank[b]], t["leaf_hi"][brank[b]]
    return Blo, Bhi, Clo, Chi
