"""Run every command of the README in a fresh virtual environment that has only ``pip install .``.

The README promises that its examples work after its first quick-start command alone; this
checks it: a new venv, the package installed without extras, then each ``intervalcdpr ...``
line of the README's code blocks (``\\`` continuations joined) run in a scratch folder holding a
copy of ``examples/``. Any non-zero exit fails the check.
"""
from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def commands(readme: str) -> list[str]:
    out, in_block, pending = [], False, ""
    for line in readme.splitlines():
        if line.startswith("```"):
            in_block = not in_block
            continue
        if not in_block:
            continue
        line = pending + line.strip()
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        if line.startswith("pip install . && "):
            line = line[len("pip install . && "):]
        if line.startswith("intervalcdpr "):
            out.append(line)
    return out


def main() -> int:
    cmds = commands((ROOT / "README.md").read_text())
    if not cmds:
        print("readme examples: no command found in README.md")
        return 1
    with tempfile.TemporaryDirectory(prefix="readme-examples-") as tmp:
        venv = pathlib.Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        pip = venv / "bin" / "pip"
        subprocess.run([str(pip), "install", "--quiet", str(ROOT)], check=True)
        work = pathlib.Path(tmp) / "work"
        shutil.copytree(ROOT / "examples", work / "examples")
        env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
        env.pop("PYTHONPATH", None)
        failed = 0
        for cmd in cmds:
            t0 = time.perf_counter()
            r = subprocess.run(["bash", "-c", cmd], cwd=work, env=env, capture_output=True, text=True, timeout=900)
            status = "ok" if r.returncode == 0 else f"FAILED (exit {r.returncode})"
            print(f"readme example: {cmd[:100]}  -> {status} in {time.perf_counter() - t0:.1f} s")
            if r.returncode != 0:
                failed += 1
                print(r.stdout[-2000:], r.stderr[-2000:], sep="\n")
        print(f"readme examples: {len(cmds) - failed} ok, {failed} failing")
        return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
