"""A long fuzz of the link's receive path on both sides: the hypothesis tests of
tests/test_fuzz.py and of the fast codec against pymavlink (tests/test_codec.py) with many more
examples (PIL_FUZZ_EXAMPLES), and the count of inputs each ran.

    python benchmarks/fuzz_link.py --examples 100000      # one pytest process, its inputs counted
    python benchmarks/fuzz_link.py --examples 20000 --json

Exits non-zero if any test fails (hypothesis prints the smallest failing input), or if
hypothesis's statistics name no input run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fuzz(examples: int) -> dict:
    """Run the fuzz tests with ``examples`` examples each; {test: inputs run}, and "ok"."""
    env = dict(os.environ, PIL_FUZZ_EXAMPLES=str(examples))
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          str(ROOT / "tests" / "test_fuzz.py"),
                          str(ROOT / "tests" / "test_codec.py"), "--hypothesis-show-statistics"],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    counts, test = {}, None
    for line in out.stdout.splitlines():
        m = re.search(r"test_(?:fuzz|codec)\.py::(\w+)", line)
        if m:
            test = m.group(1)
        # one line per phase (explicit, reuse, generate, shrink): hypothesis 6.x writes "N
        # passing, M failing, and K invalid test cases", earlier ones "N passing examples, M
        # failing examples"
        m = re.search(r"(\d+) passing(?: examples)?, (\d+) failing", line)
        if m and test:
            counts[test] = counts.get(test, 0) + int(m.group(1)) + int(m.group(2))
    # a passing run whose statistics name no input ran nothing this script can vouch for
    ok = out.returncode == 0 and bool(counts)
    return {"ok": ok, "inputs": counts, "total": sum(counts.values()),
            "output": "" if ok else (out.stdout[-4000:] if out.returncode else
                                     "no hypothesis statistics found in pytest's output")}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--examples", type=int, default=10000, help="inputs per test (default 10000)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    a = p.parse_args()
    result = fuzz(a.examples)
    if a.json:
        print(json.dumps(result, indent=2))
    else:
        for test, n in result["inputs"].items():
            print(f"{test:60s} {n:8d} inputs")
        print(f"{'total':60s} {result['total']:8d} inputs, "
              f"{'no failure' if result['ok'] else 'FAILED'}")
        if not result["ok"]:
            print(result["output"])
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
