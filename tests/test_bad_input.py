"""Every wrong input of the bad-input table (docs/bad_input.md) gives its message."""

import pytest
from bad_input_cases import CASES


@pytest.mark.parametrize("case", CASES, ids=[c.what for c in CASES])
def test_bad_input_message(case, tmp_path):
    with pytest.raises(case.exc) as exc:
        case.run(tmp_path)
    text = str(exc.value) + " " + str(getattr(exc.value, "__cause__", "") or "")
    assert case.expect in text, text
