#!/usr/bin/env python
"""Print the bad-input table (function, argument, input, outcome) as markdown.

Runs the cases of tests/bad_inputs_cases.py -- the ones tests/test_bad_inputs.py
checks -- one module per interpreter, and prints a per-module summary followed
by the full table.

    PYTHONPATH=python python scripts/bad_input_table.py [module ...] > bad_inputs.md
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

TESTS = Path(__file__).resolve().parent.parent / "tests"
sys.path.insert(0, str(TESTS))

from bad_inputs_cases import MODULES  # noqa: E402


def main(argv: list[str]) -> int:
    modules = argv or list(MODULES)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), *filter(None, [env.get("PYTHONPATH")])])
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for m in modules:
            out = Path(tmp) / f"{m}.json"
            proc = subprocess.run(
                [sys.executable, str(TESTS / "bad_inputs_cases.py"), m, str(out)],
                env=env,
                capture_output=True,
                text=True,
            )
            if proc.returncode != 0:
                results.append(
                    {
                        "module": m,
                        "rows": [],
                        "uncovered": [],
                        "crash": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}",
                    }
                )
            else:
                results.append(json.loads(out.read_text()))
    print("# Bad inputs: outcome per public function\n")
    print(
        "| module | functions | cases | refused (ValueError/TypeError naming the argument) "
        "| accepted as required (layouts, None defaults, parsable text) | failing | uncovered names |"
    )
    print("|---|---|---|---|---|---|---|")
    total = Counter()
    for r in results:
        rows = r["rows"]
        c = Counter()
        for x in rows:
            c["cases"] += 1
            if not x["ok"]:
                c["failing"] += 1
            elif x["expect"] in ("same", "close") or x["outcome"].startswith("accepted"):
                c["accepted"] += 1
            else:
                c["refused"] += 1
        total.update(c)
        funcs = len({x["func"] for x in rows})
        total["functions"] += funcs
        note = r.get("crash", "")
        print(
            f"| {r['module']} | {funcs} | {c['cases']} | {c['refused']} | {c['accepted']} | "
            f"{c['failing']}{' CRASH ' + note if note else ''} | {', '.join(r['uncovered']) or '-'} |"
        )
    print(
        f"| **all** | {total['functions']} | {total['cases']} | {total['refused']} | {total['accepted']} | "
        f"{total['failing']} | |"
    )
    print("\n| function | argument | input | outcome | ok |")
    print("|---|---|---|---|---|")
    for r in results:
        for x in r["rows"]:
            out = x["outcome"] + (f": {x['detail'][:90]}" if x["detail"] and not x["ok"] else "")
            out = out.replace("|", "\\|").replace("\n", " ")
            print(f"| {x['func']} | {x['arg']} | {x['input']} | {out} | {'yes' if x['ok'] else '**NO**'} |")
    return 1 if total["failing"] or any("crash" in r for r in results) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
