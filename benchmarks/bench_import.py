"""Start-up cost: `import hierarl` and `hierarl --help`, against `import numpy` in the same run.

Every figure is the best of N fresh interpreters (the least disturbed by other work), and the
ratio to a baseline measured the same way in the same run: `python -c "import numpy"` for
wall time, and numpy's own cumulative import time (`-X importtime`) for the import-time
difference.

    python benchmarks/bench_import.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys

from _timing import best_of, positive_int


def _wall(code: str, repeats: int) -> float:
    return best_of(lambda: subprocess.run([sys.executable, "-c", code], check=True,
                                          capture_output=True), repeats)


def _cumulative_us(module: str, repeats: int) -> dict[str, int]:
    """The smallest cumulative import time (microseconds) of `module` and of numpy in it."""
    best: dict[str, int] = {}
    for _ in range(repeats):
        err = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"],
                             check=True, capture_output=True, text=True).stderr
        for line in err.splitlines():
            m = re.match(r"import time:\s+\d+ \|\s+(\d+) \|\s*(\S+)$", line)
            if m and m.group(2) in (module, "numpy"):
                best[m.group(2)] = min(best.get(m.group(2), 10**12), int(m.group(1)))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=positive_int, default=5)
    args = parser.parse_args()
    numpy = _wall("import numpy", args.repeats)
    rows = {"import hierarl": _wall("import hierarl", args.repeats),
            "import hierarl as hr; hr.GripperBlock": _wall(
                "import hierarl as hr; hr.GripperBlock", args.repeats),
            "hierarl --help": _wall("import sys; sys.argv = ['hierarl', '--help']\n"
                                    "from hierarl.cli import main\n"
                                    "try: main()\nexcept SystemExit: pass", args.repeats)}
    print(f"baseline `python -c 'import numpy'`: {numpy * 1e3:.0f} ms wall")
    for name, wall in rows.items():
        print(f"{name:40s} {wall * 1e3:7.0f} ms wall  {wall / numpy:5.2f}x numpy  "
              f"(+{(wall - numpy) * 1e3:.0f} ms)")
    cumulative = _cumulative_us("hierarl", args.repeats)
    print(f"-X importtime: hierarl {cumulative.get('hierarl', 0) / 1e3:.1f} ms cumulative "
          f"(numpy {cumulative.get('numpy', 0) / 1e3:.1f} ms of it, or not imported)")


if __name__ == "__main__":
    main()
