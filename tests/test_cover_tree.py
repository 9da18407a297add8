"""The file form of the cover tree (intervalcdpr/cover_tree.py): streams that decode to what was packed.

* any tree (random shapes, bounds, cuts, boxes) packs and decodes to the same arrays, and the
  decoded shape (parent, side, depth) is the tree's, computed here on its own;
* a file of encoding 1 (zlib + base64, cuts as byte planes, contractions as rows: written here by
  an independent writer of that layout) decodes to the same arrays as its encoding-2 form;
* every malformed stream is a CertificateError naming the field, a cut tree a ValueError, and no
  corruption of the text ever raises anything else;
* on a real search (Carricato's robot, taut set {1, 3}) the new form is at most 0.80 of the old
  one's bytes (measured 0.766), and the checker's rebuilt boxes are bit for bit those of the old form.
"""
import base64
import copy
import json
import lzma
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from intervalcdpr import cover_tree as ct
from intervalcdpr.certificate import CertificateError

LEAVES = (ct.OPEN, ct.EMPTY, ct.COVERED, ct.KEMPTY, ct.ROOT, ct.SETTLED, ct.UNDECIDED)
ARRAYS = ("codes", "var", "cut", "q", "leaf_lo", "leaf_hi", "aux")


def random_tree(seed: int, d: int, splits: int, p_zero: float):
    """A random tree with ``splits`` SPLIT nodes in preorder, its arrays and, computed from the
    tree built here, each node's parent, side and depth."""
    rng = np.random.default_rng(seed)
    children = {0: None}            # node id -> (left, right) or None (a leaf)
    for k in range(splits):         # split a random leaf
        leaf = rng.choice([i for i, c in children.items() if c is None])
        a, b = 2 * k + 1, 2 * k + 2
        children[leaf], children[a], children[b] = (a, b), None, None
    order, parent, left, depth = [], [], [], []
    stack = [(0, -1, False, 0)]
    while stack:
        i, p, is_left, dp = stack.pop()
        pos = len(order)
        order.append(i)
        parent.append(p)
        left.append(is_left)
        depth.append(dp)
        if children[i] is not None:
            stack.append((children[i][1], pos, False, dp + 1))
            stack.append((children[i][0], pos, True, dp + 1))
    codes = np.array([ct.SPLIT if children[i] is not None else rng.choice(LEAVES) for i in order], dtype=np.uint8)
    ns = int(np.sum(codes == ct.SPLIT))
    nb = int(np.sum(np.isin(codes, ct.WITH_BOX) & (codes != ct.SPLIT)))
    na = int(np.sum(np.isin(codes, ct.WITH_AUX)))
    q = rng.integers(1, 256, size=(ns, 2 * d)).astype(np.uint8)
    q[rng.random(q.shape) < p_zero] = 0
    # cut XOR words: 0 (the default cut), or a few low bytes set, now and then all of them
    nbytes = rng.integers(0, 9, size=ns)
    words = rng.integers(0, 2 ** 63, size=ns, dtype=np.uint64) * np.uint64(2) + rng.integers(0, 2, size=ns, dtype=np.uint64)
    mask = np.where(nbytes >= 8, np.uint64(2 ** 64 - 1), (np.uint64(1) << (8 * nbytes).astype(np.uint64)) - np.uint64(1))
    lo = rng.normal(size=(nb, d)) * 10.0 ** rng.integers(-5, 5, size=(nb, 1))
    hi = lo + np.abs(rng.normal(size=(nb, d))) * 10.0 ** rng.integers(-12, 0, size=(nb, 1))
    t = {"codes": codes, "var": rng.integers(0, d, size=ns), "cut": (words & mask).astype("<u8"),
         "q": q.astype(float), "leaf_lo": lo, "leaf_hi": hi, "aux": rng.integers(0, 2 ** 31 - 1, size=na)}
    return t, np.array(parent), np.array(left), np.array(depth)


def assert_same(a: dict, b: dict):
    for k in ARRAYS:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k]), k


def v1_form(t: dict) -> dict:
    """The tree in encoding 1, the layout written before encoding 2 (no ``encoding`` field)."""
    def pack(raw: bytes) -> str:
        return base64.b64encode(zlib.compress(raw, 6)).decode("ascii")
    planes = np.asarray(t["cut"], dtype="<u8").view(np.uint8).reshape(-1, 8).T
    return {"nodes": len(t["codes"]), "codes": pack(t["codes"].astype(np.uint8).tobytes()),
            "var": pack(np.asarray(t["var"]).astype(np.uint8).tobytes()), "cut": pack(planes.tobytes()),
            "contracted": pack(np.asarray(t["q"]).astype(np.uint8).T.tobytes()),
            "leaf_boxes": pack(np.concatenate([t["leaf_lo"], t["leaf_hi"]], axis=1).astype("<f8").tobytes()),
            "aux": pack(np.asarray(t["aux"]).astype("<i4").tobytes())}


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(seed=st.integers(0, 2 ** 32 - 1), d=st.integers(1, 25), splits=st.integers(0, 80),
       p_zero=st.sampled_from([0.0, 0.5, 0.9, 1.0]))
def test_any_tree_packs_and_decodes_to_the_same_arrays(seed, d, splits, p_zero):
    t, parent, left, depth = random_tree(seed, d, splits, p_zero)
    tree = json.loads(json.dumps(ct.pack_tree(t)))          # through JSON, as in a file
    assert tree["encoding"] == ct.ENCODING
    back = ct.decode_cover(tree, d)
    assert_same(t, back)
    assert np.array_equal(back["parent"], parent) and np.array_equal(back["left"], left)
    assert np.array_equal(back["depth"], depth)
    assert_same(t, ct.decode_cover(v1_form(t), d))          # encoding 1 files decode to the same arrays


def test_contraction_layout_is_a_mask_then_the_nonzero_bounds():
    """Two nodes, d = 3: the mask bits in the order lo_0, hi_0, lo_1, ..., the bounds column by column."""
    q = np.array([[0, 5, 0, 7, 0, 0],          # lo_1 = 5, hi_0 = 7
                  [1, 0, 0, 0, 0, 9]], dtype=np.uint8)     # lo_0 = 1, hi_2 = 9
    raw = ct._contraction_bytes(q)
    assert raw == bytes([0b01100000, 0b10000100, 1, 7, 5, 9])
    assert np.array_equal(ct._contraction_from_bytes(raw, 2, 3, "x"), q)


@pytest.fixture(scope="module")
def small_tree():
    t, *_ = random_tree(7, 5, 40, 0.6)
    return t


def _xz(raw: bytes) -> str:
    return base64.b85encode(lzma.compress(raw, format=lzma.FORMAT_XZ)).decode("ascii")


def _malformations(t):
    ns = int(np.sum(t["codes"] == ct.SPLIT))
    nb = len(t["leaf_lo"])
    good = ct.pack_tree(t)
    mask = ct._contraction_bytes(np.asarray(t["q"]).astype(np.uint8))
    width = ns * 2                              # d = 5: 10 mask bits, 2 bytes per node
    padded = bytearray(mask)
    padded[1] |= 1                              # a padding bit of node 0
    zeroed = bytearray(mask)
    zeroed[-1] = 0                              # the last stored bound 0
    return [
        ("codes", 17, "tree.codes"), ("codes", "no base85 \"", "tree.codes"),
        ("codes", base64.b85encode(b"not xz").decode(), "tree.codes"),
        ("codes", good["codes"][:-10], "tree.codes"),                   # a cut stream
        ("codes", _xz(t["codes"].tobytes()[:-1]), "tree.codes"),        # a node short
        ("codes", _xz(t["codes"].tobytes() + b"\x02"), "tree.codes"),   # a node too many
        ("codes", _xz(bytes([9]) + t["codes"].tobytes()[1:]), "tree.codes"),  # unknown code
        ("var", _xz(bytes([5] * ns)), "tree.var"),                       # not a variable (d = 5)
        ("cut", _xz(bytes(8 * ns - 1)), "tree.cut"),
        ("contracted", _xz(bytes(padded)), "tree.contracted"),
        ("contracted", _xz(bytes(zeroed)), "tree.contracted"),
        ("contracted", _xz(mask + b"\x01"), "tree.contracted"),            # a bound the mask lacks
        ("contracted", _xz(mask[:width - 1]), "tree.contracted"),          # the mask cut
        ("leaf_boxes", _xz(np.full(2 * 5 * nb, np.nan).tobytes()), "tree.leaf_boxes"),
        ("leaf_boxes", _xz(np.concatenate([t["leaf_hi"] + 1, t["leaf_hi"]], axis=1).tobytes()), "tree.leaf_boxes"),
        ("aux", _xz(b""), "tree.aux"), ("nodes", 0, "tree.nodes"), ("nodes", True, "tree.nodes"),
        ("encoding", 3, "tree.encoding"), ("encoding", True, "tree.encoding"), ("encoding", "2", "tree.encoding"),
    ]


def test_malformed_streams_are_certificate_errors_naming_the_field(small_tree):
    good = ct.pack_tree(small_tree)
    ct.decode_cover(good, 5)
    xz_after = good["aux"]
    raw = base64.b85decode(xz_after)
    cases = _malformations(small_tree) + [("aux", base64.b85encode(raw + raw).decode(), "tree.aux")]  # data after
    for field, value, name in cases:
        tree = dict(good)
        tree[field] = value
        with pytest.raises(CertificateError, match=name.replace(".", r"\.")):
            ct.decode_cover(tree, 5)
    with pytest.raises(CertificateError, match="tree: expected a table"):
        ct.decode_cover([good], 5)


def test_a_cut_tree_is_a_value_error_not_a_malformed_file(small_tree):
    codes = small_tree["codes"]
    for c in (codes[:-1], np.r_[codes, [ct.EMPTY]]):       # a SPLIT lacks a child / a node after the end
        tree = ct.pack_tree({**small_tree, "codes": c})
        with pytest.raises(ValueError, match="tree.codes") as exc:
            ct.decode_cover(tree, 5)
        assert not isinstance(exc.value, CertificateError)


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(field=st.sampled_from(["codes", "var", "cut", "contracted", "leaf_boxes", "aux"]), data=st.data())
def test_no_corruption_of_the_text_raises_anything_but_a_value_error(small_tree, field, data):
    tree = ct.pack_tree(small_tree)
    text = tree[field]
    at = data.draw(st.integers(0, len(text) - 1))
    how = data.draw(st.sampled_from(["char", "cut", "insert"]))
    ch = data.draw(st.characters(min_codepoint=32, max_codepoint=126))
    tree[field] = {"char": text[:at] + ch + text[at + 1:], "cut": text[:at],
                   "insert": text[:at] + ch + text[at:]}[how]
    try:
        back = ct.decode_cover(tree, 5)
    except ValueError:
        return
    assert len(back["codes"]) == len(small_tree["codes"])   # decoded: a well-formed tree of that size


@pytest.fixture(scope="module")
def real_certificate():
    from intervalcdpr.robot import load_robot
    from solvers.dgp import solve_dgp
    return json.loads(json.dumps(solve_dgp(load_robot("carricato2012-4cable"), taut=[(0, 2)],
                                           record_tree=True).certificate))


def test_a_real_tree_is_smaller_and_rebuilds_the_same_boxes(real_certificate):
    p = real_certificate["problems"][0]
    d = len(p["variables"])
    t = ct.decode_cover(p["tree"], d)
    old = v1_form(t)
    streams = ("codes", "var", "cut", "contracted", "leaf_boxes", "aux")
    new_bytes = sum(len(p["tree"][k]) for k in streams)
    old_bytes = sum(len(old[k]) for k in streams)
    assert new_bytes <= 0.80 * old_bytes, (new_bytes, old_bytes)      # measured 12 980 / 16 952 = 0.766
    dlo = np.array([float.fromhex(v) for v in p["domain"]["lo"]])
    dhi = np.array([float.fromhex(v) for v in p["domain"]["hi"]])
    for a, b in zip(ct.rebuild_boxes(t, dlo, dhi), ct.rebuild_boxes(ct.decode_cover(old, d), dlo, dhi)):
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64))   # bit for bit (NaN-free boxes)


def test_a_certificate_with_a_malformed_stream_is_a_malformed_file_exit_2(real_certificate, tmp_path, capsys):
    """Through ``intervalcdpr verify``: a stream the checker cannot decode makes the file malformed
    (exit 2, one line naming the field), never a traceback and never a mere failed claim."""
    from intervalcdpr.cli import main
    c = real_certificate
    for field, value in (("contracted", base64.b85encode(b"junk").decode()), ("encoding", 7), ("cut", "\u00e9")):
        bad = copy.deepcopy(c)
        bad["problems"][0]["tree"][field] = value
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(bad))
        assert main(["verify", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "tree" in err[0], err
