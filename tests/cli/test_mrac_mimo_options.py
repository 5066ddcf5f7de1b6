"""``lyapgen design`` on bad robust options of MRAC with several inputs: exit 2, one line naming
the file, the line and the key, no file written (docs/plant-file.md §2)."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import assert_design_refused

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "examples" / "mrac2_sigma.yaml").read_text()
PROJ = GOOD.replace("{modification: sigma, sigma: 0.1}", "{modification: projection}")
BOUNDED = PROJ.replace("a1: {unknown: true, nominal: 0.0}",
                       "a1: {unknown: true, nominal: 0.0, bounds: [-1, 2]}") \
    .replace("a2: {unknown: true, nominal: 0.0}", "a2: {unknown: true, nominal: 0.0, "
             "bounds: [-1, 1]}") \
    .replace("sign: positive}", "sign: positive, bounds: [0.5, 3]}") \
    .replace("sign: negative}", "sign: negative, bounds: [-3, -0.5]}")
FULL = "[" + ", ".join("[" + ", ".join("10" if i == j else ("1" if abs(i - j) == 1 else "0")
                                       for j in range(4)) + "]" for i in range(4)) + "]"


@pytest.mark.parametrize("text, key, fragment, at", [
    (PROJ, "design.adaptation.modification", "projection needs bounds", "modification:"),
    (BOUNDED.replace("    gamma: 10\n", f"    gamma: {FULL}\n"), "design.gains.gamma",
     "needs a diagonal gamma", "gamma:"),
    (GOOD.replace("sigma: 0.1}", "sigma: -1}"), "design.adaptation.sigma", "positive",
     "modification:"),
])
def test_bad_robust_options_exit_2(tmp_path, text, key, fragment, at):
    assert_design_refused(tmp_path, text, key, fragment, at)
