"""Every number the README and the docs state about results is marked and equals its
value in docs/claims.json, which `python docs/claims.py` regenerates from the results of
the commands it names: a rerun that changes a result cannot leave a stale sentence."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("claims", ROOT / "docs" / "claims.py")
claims = importlib.util.module_from_spec(spec)
spec.loader.exec_module(claims)  # type: ignore[union-attr]


def test_the_marker_parser():
    text = "a <!--c:x.y-->1.5<!--/c--> b <!--c:z-->2 %<!--/c-->"
    assert claims.marks(text) == [("x.y", "1.5"), ("z", "2 %")]
    filled = claims.fill(text, {"x.y": {"value": "9"}, "z": {"value": "3 %"}})
    assert claims.marks(filled) == [("x.y", "9"), ("z", "3 %")]


def test_every_marked_number_is_its_claim():
    known = json.loads((ROOT / "docs" / "claims.json").read_text())
    assert len(known) >= 40
    seen = 0
    for doc in claims.DOCUMENTS:
        for key, value in claims.marks(doc.read_text()):
            assert key in known, f"{doc.name}: no claim {key!r}; run `python docs/claims.py`"
            assert value == known[key]["value"], (
                f"{doc.name}: {key} says {value!r}, the results say {known[key]['value']!r}; "
                "run `python docs/claims.py`"
            )
            seen += 1
    assert seen >= 40, "the README's Table I and findings are marked"
