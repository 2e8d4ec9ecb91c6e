"""Write tests/golden/runs.json: a fingerprint of every golden run (see tests/test_golden.py).

Run ``python tools/make_golden.py`` only when a behaviour change is intended, and say why in the same
commit: the file exists so that speed work (memoization, the compiled kernel, skipped pair checks) can
prove it changed nothing.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.test_golden import GOLDEN, fingerprint, golden_cases  # noqa: E402


def main() -> None:
    out = {key: fingerprint(sc, planner) for key, sc, planner in golden_cases(include_movingai=True)}
    GOLDEN.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(out)} fingerprints to {GOLDEN.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
