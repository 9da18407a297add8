#!/usr/bin/env python
"""The size of a ``dgp`` certificate, stream by stream: the cover tree's encoding 1 against encoding 2.

For each robot (``berti2012-ex1``, ``carricato2012-4cable``: every taut set, as
``intervalcdpr dgp ROBOT --certificate c.json`` runs it) it solves with the cover tree recorded,
or reads a certificate given with ``--from``, and for every taut set measures the characters of
each stream of the tree (``codes``, ``var``, ``cut``, ``contracted``, ``leaf_boxes``, ``aux``):

* ``encoding_2``: as written (xz + base85, :mod:`intervalcdpr.cover_tree`);
* ``encoding_1``: the same arrays in the previous layout (zlib + base64, cuts as byte planes,
  contractions as rows), written here by :func:`encoding_1`, and checked to decode to the same
  arrays (``lossless``: the checker rebuilds the same boxes from both);
* ``merge_height_1``, ``merge_height_2``: encoding 2 of the tree with every all-empty subtree of
  at most that height stored as one empty leaf (the opt-in lever of ``encode_cover``: the checker
  then proves those leaves by its own bisection, more work for it);

and the whole file (as ``intervalcdpr dgp --certificate`` writes it: JSON, indent 2) for each, the CPU seconds
of packing and decoding every tree, and the order-0 entropy of the contractions (bytes; base85
text takes 5/4 of that at least, for any layout that codes the bounds one by one). Results in ``benchmarks/results/certificate-size.json``
and a Markdown table on stdout::

    python benchmarks/bench_certificate_size.py                        # both robots, solved here
    python benchmarks/bench_certificate_size.py --from c.json          # a certificate, no solve
    python benchmarks/bench_certificate_size.py --from c.json --only berti --note "c.json: ..."
"""
from __future__ import annotations

import argparse
import base64
import copy
import json
import os
import sys
import time
import zlib
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from _env import environment  # noqa: E402

ROBOTS = {"berti": "berti2012-ex1", "carricato": "carricato2012-4cable"}
STREAMS = ("codes", "var", "cut", "contracted", "leaf_boxes", "aux")
ARRAYS = ("codes", "var", "cut", "q", "leaf_lo", "leaf_hi", "aux")


def encoding_1(t: dict) -> dict:
    """The tree's arrays (:func:`intervalcdpr.cover_tree.decode_cover`) in encoding 1, the layout
    before encoding 2: each stream zlib (level 6) and base64, cuts as 8 byte planes, contractions
    as 2d rows of one byte per SPLIT node."""
    def pack(raw: bytes) -> str:
        return base64.b64encode(zlib.compress(raw, 6)).decode("ascii")
    return {"nodes": int(len(t["codes"])), "codes": pack(t["codes"].astype(np.uint8).tobytes()),
            "var": pack(t["var"].astype(np.uint8).tobytes()),
            "cut": pack(np.asarray(t["cut"], "<u8").view(np.uint8).reshape(-1, 8).T.tobytes()),
            "contracted": pack(t["q"].astype(np.uint8).T.tobytes()),
            "leaf_boxes": pack(np.concatenate([t["leaf_lo"], t["leaf_hi"]], axis=1).astype("<f8").tobytes()),
            "aux": pack(t["aux"].astype("<i4").tobytes())}


def merged(t: dict, height: int) -> dict:
    """The tree's arrays with its all-empty subtrees of at most ``height`` merged."""
    from intervalcdpr.cover_tree import merge_empty_subtrees
    codes, keep = merge_empty_subtrees(t["codes"], height)
    return {**t, "codes": codes, "var": t["var"][keep], "cut": t["cut"][keep], "q": t["q"][keep]}


def order0_bytes(q: np.ndarray) -> float:
    """The order-0 entropy of the quantized bounds, column by column, in bytes: what any coder of
    each bound on its own (given its column) needs at least, whatever its layout."""
    bits = 0.0
    for col in np.asarray(q, dtype=np.int64).T:
        c = np.bincount(col, minlength=256)
        pr = c[c > 0] / len(col)
        bits -= len(col) * float(np.sum(pr * np.log2(pr)))
    return bits / 8


def measure(cert: dict) -> dict:
    from intervalcdpr.cover_tree import decode_cover, pack_tree

    forms = ("encoding_1", "encoding_2", "merge_height_1", "merge_height_2")
    files = {f: copy.deepcopy(cert) for f in forms}
    sets, pack_s, decode_s, lossless = [], 0.0, 0.0, True
    for k, p in enumerate(cert["problems"]):
        if "tree" not in p:
            continue
        d = len(p["variables"])
        t0 = time.process_time()
        t = decode_cover(p["tree"], d)
        decode_s += time.process_time() - t0
        t0 = time.process_time()
        trees = {"encoding_1": encoding_1(t), "encoding_2": pack_tree(t),
                 "merge_height_1": pack_tree(merged(t, 1)), "merge_height_2": pack_tree(merged(t, 2))}
        pack_s += time.process_time() - t0
        old = decode_cover(trees["encoding_1"], d)
        lossless &= all(np.array_equal(old[a], t[a]) for a in ARRAYS)
        row = {"taut": p["taut"], "nodes": int(len(t["codes"])), "variables": d,
               "contracted_order0_bytes": order0_bytes(t["q"])}
        for f, tree in trees.items():
            files[f]["problems"][k]["tree"] = tree
            row[f] = {s: len(tree[s]) for s in STREAMS}
            row[f]["nodes"] = tree["nodes"]
        sets.append(row)
    total = {f: {s: sum(r[f][s] for r in sets) for s in STREAMS} for f in forms}
    return {"sets": sets, "streams_total": total, "lossless": bool(lossless),
            "contracted_order0_bytes": sum(r["contracted_order0_bytes"] for r in sets),
            "file_bytes": {f: len(json.dumps(c, indent=2)) for f, c in files.items()},
            "pack_cpu_s": pack_s, "decode_cpu_s": decode_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(ROBOTS), default=None,
                    help="the robots to solve (default: both, or none with --from)")
    ap.add_argument("--from", dest="files", nargs="*", default=(), help="certificates to measure too")
    ap.add_argument("--note", default="", help="where the --from files come from (recorded)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "certificate-size.json"))
    args = ap.parse_args()
    only = args.only if args.only is not None else ([] if args.files else sorted(ROBOTS))
    out = {"environment": environment(), "note": args.note, "runs": {}}
    for f in args.files:
        cert = json.loads(Path(f).read_text())
        out["runs"][f"{cert['robot']['name']} ({Path(f).name})"] = measure(cert)
    if only:
        from intervalcdpr.robot import load_robot
        from solvers.dgp import solve_dgp
        for key in only:
            t0 = time.process_time()
            res = solve_dgp(load_robot(ROBOTS[key]), record_tree=True)
            solve_s = time.process_time() - t0
            out["runs"][ROBOTS[key]] = {"solve_cpu_s": solve_s, **measure(json.loads(json.dumps(res.certificate)))}
    Path(args.out).write_text(json.dumps(out, indent=1))
    print("| robot | form | " + " | ".join(STREAMS) + " | file |")
    print("|---|---|" + "---|" * (len(STREAMS) + 1))
    for name, run in out["runs"].items():
        for f, streams in run["streams_total"].items():
            print(f"| {name} | {f} | " + " | ".join(f"{streams[s] / 1e3:.1f} kB" for s in STREAMS)
                  + f" | {run['file_bytes'][f] / 1e6:.3f} MB |")
        print(f"\n{name}: lossless {run['lossless']}, pack {run['pack_cpu_s']:.1f} s, decode "
              f"{run['decode_cpu_s']:.2f} s CPU, contractions' order-0 entropy "
              f"{run['contracted_order0_bytes'] / 1e3:.1f} kB\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
