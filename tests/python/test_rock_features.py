"""Grain features' ground truth from Python (docs/rocks.md#inside-the-grains): the grain
table's feature columns against what the scene asked, modes summed by the grain's mineral,
and the scan's features label codes."""

from __future__ import annotations

import numpy as np
import pytest

from thinsection import Scene, _core, rocks
from thinsection.scale.scan import FEATURE_CODES

pytestmark = pytest.mark.skipif(
    not hasattr(_core.SceneFile, "grains"), reason="the core has no SceneFile.grains(): rebuild the extension"
)

FEATURED = """
[rock]
minerals = { quartz = 0.5, labradorite = 0.5 }
undulose = { quartz = 20 }
zoning = { labradorite = { core_an = 70, rim_an = 40, profile = "normal", bands = 4 } }
grain_size_um = 150
seed = 3
[film]
width = 96
height = 96
field_of_view_um = 1500
"""


def test_the_grain_table_holds_each_entrys_feature_and_truth():
    g = rocks.grains(Scene.from_toml(FEATURED))
    table = g.table
    shown = {int(i) for i in np.unique(g.ids) if i != rocks.NO_GRAIN}
    kinds = {table[i]["feature"] for i in shown}
    # every pixel is in a domain: the hosts keep no pixels
    assert kinds == {"undulose", "zone"}, kinds
    for i in shown:
        e = table[i]
        host = table[e["parent"]]
        assert host["feature"] == "host" and host["parent"] == host["id"]
        assert e["host_mineral"] == host["mineral"]
        if e["feature"] == "zone":
            assert e["an"] in (70.0, 60.0, 50.0, 40.0)
            assert e["mineral"] == f"plagioclase_an{e['an']:g}"
            assert e["euler_deg"] == host["euler_deg"]  # the grain's lattice
        else:
            assert e["an"] is None and e["mineral"] == "quartz"
            assert abs(e["bend_deg"]) <= 20 * 1.5  # 20°/mm over at most 1.5 mm
    # modes by the grains' minerals, not by the shells' compositions
    assert set(g.modes) == {"quartz", "labradorite"}
    assert abs(sum(g.modes.values()) - 1.0) < 1e-9


def test_feature_codes_follow_the_core_kinds():
    # the scan's features layer: code k + 1 for kind k (rock::features::Kind)
    assert FEATURE_CODES == ("host", "twin", "subgrain", "undulose", "zone", "lamella", "alteration")
