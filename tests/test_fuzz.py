import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

import fuzz  # noqa: E402


def test_short_fixed_seed_fuzz_pass_finds_no_crash():
    failures = fuzz.run(iterations=400, seed=12345)
    assert failures == [], failures[:3]
