import hashlib
from pathlib import Path

import numpy as np
import pytest

import codec

CONFORMANCE = Path(__file__).parent / "data" / "conformance"
ENTRIES = [line.split() for line in (CONFORMANCE / "md5.txt").read_text().splitlines()]


@pytest.mark.parametrize("md5,name,shape,dtype", ENTRIES, ids=[e[1] for e in ENTRIES])
def test_reference_files_decode_to_their_recorded_pixels(md5, name, shape, dtype):
    decoded = codec.decode((CONFORMANCE / name).read_bytes(), strict=True)
    assert "x".join(map(str, decoded.shape)) == shape and str(decoded.dtype) == dtype
    assert hashlib.md5(np.ascontiguousarray(decoded).tobytes()).hexdigest() == md5


def test_every_reference_file_is_listed():
    listed = {e[1] for e in ENTRIES}
    assert listed == {p.name for p in CONFORMANCE.glob("*.tri")} and len(listed) >= 11


INVALID = CONFORMANCE / "invalid"
RULES = [line.split() for line in (INVALID / "rules.txt").read_text().splitlines()]


@pytest.mark.parametrize("name,rule", RULES, ids=[r[0] for r in RULES])
def test_must_reject_files_are_rejected_for_their_rule(name, rule):
    with pytest.raises(codec.TriFormatError) as err:
        codec.decode((INVALID / name).read_bytes())
    assert err.value.rule == rule and f"[{rule}]" in str(err.value)


def test_every_must_reject_file_is_listed():
    assert {r[0] for r in RULES} == {p.name for p in INVALID.glob("*.tri")}
