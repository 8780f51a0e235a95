"""An SRDF's disabled link pairs leave the self-collision pairs (SerialChain.from_urdf(srdf=...),
the robots of rr.examples with their shipped SRDFs)."""

from __future__ import annotations

import pytest

import redres as rr
from redres.model.robots.urdf import disabled_pairs
from redres.model.world.self_collision import self_collision_pairs

if not rr.examples.robot_package_dirs():
    pytest.skip("needs example-robot-data (the robots extra)", allow_module_level=True)


def _pairs(arm) -> set[frozenset[str]]:
    return {frozenset((a.name, b.name)) for a, b in self_collision_pairs(arm, tuple(arm.capsules))}


def test_the_pandas_srdf_leaves_out_the_pairs_it_disables():
    pytest.importorskip("trimesh")
    srdf = rr.examples.robot_srdf("panda")
    assert srdf is not None and srdf.name == "panda.srdf"
    disabled = disabled_pairs(srdf)
    assert frozenset(("panda_hand", "panda_link6")) in disabled  # "Never" in the SRDF
    arm = rr.examples.robot("panda", collision="mesh")
    bare = rr.examples.robot("panda", collision="mesh", srdf=None)
    assert arm.disabled_collisions == disabled and bare.disabled_collisions == frozenset()
    with_srdf, without = _pairs(arm), _pairs(bare)
    assert with_srdf == without - disabled and len(without) == 28 and len(with_srdf) == 12
    pb = rr.Problem(arm, rr.Circle((0.5, 0.0, 0.4), 0.1, normal=(0, 0, 1), period=2.0), tf=2.0, N=10)
    names = pb.obstacle_pairs[-1]
    assert "capsules panda_link6-panda_hand" not in names and len(names) == 12


def test_a_missing_or_broken_srdf_is_refused_by_name(tmp_path):
    urdf = rr.examples.robot_urdf("panda")
    with pytest.raises(rr.FileAccessError, match="no SRDF file"):
        rr.SerialChain.from_urdf(urdf, end_effector="panda_hand", srdf=tmp_path / "none.srdf")
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><disable_collisions link1='a'")
    with pytest.raises(rr.FileFormatError, match="not an SRDF"):
        rr.SerialChain.from_urdf(urdf, end_effector="panda_hand", srdf=bad)
    assert rr.examples.robot_srdf("ur10") is None  # example-robot-data ships none for it
