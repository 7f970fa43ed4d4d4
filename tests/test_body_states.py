"""A body model's joint states in results: saved, validated on load, and drawn as they are.

Short MuJoCo runs (one biped on rigid ground, a few time units) of every body model with joints.
"""

from __future__ import annotations

import io
import json
import zipfile

import mujoco
import numpy as np
import pytest

import mjbridge
from mjbridge import layout
from mjbridge.errors import MjbridgeError
from mjbridge.mujoco import bodies
from mjbridge.mujoco.engine import open_crowd
from mjbridge.params import CrowdParams, RunParams, Scenario, SurfaceParams
from mjbridge.result import Result, load_result

JOINTED = [b for b in bodies.names() if b != bodies.POINT_MASS.name]
W, H = 96, 64


def _scenario(body: str, duration: float = 4.0, kind: str = "ground") -> Scenario:
    return Scenario(surface=SurfaceParams(kind=kind), crowd=CrowdParams(pedestrians=2.0, groups=2),
                    run=RunParams(duration=duration, engine="mujoco", body=body))


@pytest.fixture(scope="module", params=JOINTED)
def saved(request, tmp_path_factory):
    """A short run of each body model with joints, and its file."""
    result = mjbridge.simulate(_scenario(request.param))
    path = result.save(tmp_path_factory.mktemp("bodies") / f"{request.param}.npz")
    return result, path


def _rewrite(src, dst, drop=(), arrays=None, meta=None):
    """A copy of the result file ``src`` with members dropped or replaced (unchecked)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            key = info.filename[:-4]
            if key in drop:
                continue
            data = zin.read(info)
            if meta is not None and key == "meta":
                m = json.loads(str(np.load(io.BytesIO(data), allow_pickle=False)))
                m.update(meta)
                buf = io.BytesIO()
                np.save(buf, np.array(json.dumps(m)))
                data = buf.getvalue()
            if arrays is not None and key in arrays:
                buf = io.BytesIO()
                np.save(buf, arrays[key])
                data = buf.getvalue()
            zout.writestr(info, data)
    return dst


def test_joint_states_are_mujocos_and_round_trip(saved):
    """Every joint besides the root's slides is saved at every sample, its columns named by the
    model's joints; the file reads back array for array."""
    result, path = saved
    crowd_joints = bodies.joint_layout(open_crowd(result.scenario).m, result.groups)
    assert result.joint_names == crowd_joints.names
    q, v = len(result.joint_names[0]), len(result.joint_names[1])
    assert q > 0 and v > 0
    assert result.joint_pos.shape == (result.t.size, result.groups, q)
    assert result.joint_vel.shape == (result.t.size, result.groups, v)
    back = load_result(path)
    assert back.joint_names == result.joint_names
    assert result.joint_force.shape == (result.t.size, result.groups, v)
    for name in ("joint_pos", "joint_vel", "joint_force", "body", "t"):
        a, b = getattr(result, name), getattr(back, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), name
    # the joints move: they are the walking body's, not a constant
    assert np.ptp(result.joint_pos, axis=0).max() > 1e-3


def test_ball_joints_are_unit_quaternions(saved):
    result, _ = saved
    pos = result.joint_names[0]
    for i, name in enumerate(pos):
        if name.endswith(":qw"):
            norm = np.linalg.norm(result.joint_pos[..., i:i + 4], axis=-1)
            np.testing.assert_allclose(norm, 1.0, atol=1e-12)


def test_the_point_mass_saves_no_joints(tmp_path):
    result = mjbridge.simulate(_scenario("point-mass", duration=1.0))
    assert result.joint_pos is None and result.joint_names is None
    back = load_result(result.save(tmp_path / "pm.npz"))
    assert back.joint_pos is None and back.joint_vel is None


def test_joint_states_are_validated_on_load(saved, tmp_path):
    result, path = saved
    q = result.joint_pos.copy()
    cases = {
        "no.npz": (dict(drop=("joint_pos",)), "without joint_pos"),
        "short.npz": (dict(arrays={"joint_pos": q[:, :, 1:]}), "joint_pos has shape"),
        "names.npz": (dict(meta={"joints": {"positions": ["a"], "velocities": []}}),
                      "joint_pos has shape"),
        "nometa.npz": (dict(meta={"joints": None}), "metadata joints"),
        "v2.npz": (dict(meta={"format_version": 2}), "saved no joint states"),
    }
    half = q.copy()
    half[3, 0, 0] = np.nan
    cases["nan.npz"] = (dict(arrays={"joint_pos": half}), "all numbers")
    gap = q.copy()
    gap[3, 0, :] = np.nan
    cases["gap.npz"] = (dict(arrays={"joint_pos": gap}), "NaN")
    for name, (change, words) in cases.items():
        bad = _rewrite(path, tmp_path / name, **change)
        with pytest.raises(MjbridgeError) as exc:
            load_result(bad)
        assert words in str(exc.value), (name, str(exc.value))
    # a result of the point mass may not carry joints
    r = mjbridge.simulate(_scenario("point-mass", duration=1.0))
    r.joint_pos = np.zeros((r.t.size, r.groups, 1))
    r.joint_vel = np.zeros((r.t.size, r.groups, 1))
    r.joint_names = (("j",), ("j",))
    with pytest.raises(MjbridgeError, match="refusing to save"):
        r.save(tmp_path / "pm.npz")


def test_joint_forces_are_versioned_and_validated(saved, tmp_path):
    """Format 4 saves the actuators' joint forces; a format 3 file (joint states, no forces)
    still reads, without them; a format 3 file that holds them, or a format 4 file without
    them, is refused by name."""
    result, path = saved
    v3 = load_result(_rewrite(path, tmp_path / "v3.npz", drop=("joint_force",),
                              meta={"format_version": 3}))
    assert v3.joint_force is None
    np.testing.assert_array_equal(v3.joint_pos, result.joint_pos)
    cases = {
        "v3force.npz": (dict(meta={"format_version": 3}), "from version 4 on"),
        "noforce.npz": (dict(drop=("joint_force",)), "without joint_force"),
        "shortforce.npz": (dict(arrays={"joint_force": result.joint_force[:, :, 1:]}),
                           "joint_force has shape"),
    }
    for name, (change, words) in cases.items():
        with pytest.raises(MjbridgeError) as exc:
            load_result(_rewrite(path, tmp_path / name, **change))
        assert words in str(exc.value), (name, str(exc.value))


def test_layout_describes_the_joint_members():
    assert layout.BY_NAME["joint_force"].since == layout.FORMAT_VERSION == 4
    assert "joint_force" not in {m.name for m in layout.members_for(False, False, True, 3)}
    for name in ("joint_pos", "joint_vel", "joint_force"):
        m = layout.BY_NAME[name]
        assert m.carried == layout.BODY and m.nan == layout.ROWS
    assert not any(m.carried == layout.BODY for m in layout.members_for(False, False))
    assert ({"joint_pos", "joint_vel", "joint_force"}
            <= {m.name for m in layout.members_for(False, False, True)})


def test_the_drawn_body_is_the_saved_one(saved):
    """At every sample the video's model holds the saved joint positions and its centre of mass
    is the saved one; the stance leg (the tendon from the drawn stance foot to the drawn hip) is
    as long as the engine held it, l0 to within the soft leg's ~1e-7 (mjbridge.mujoco.build),
    and a trunk's drawn orientation is the saved quaternion (its tilt from upright too)."""
    from mjbridge.render import Scene

    result, path = saved
    result = Result.load(path)
    with Scene(result, W, H) as scene:
        m, d = scene.model, scene.data
        lay = scene._joints
        leg = [scene.model.tendon(f"biped{j}/leg").id for j in range(result.groups)]
        for k in range(2, result.t.size - 1, 5):
            scene._set_pose(scene.replay.pose(float(result.t[k])))
            mujoco.mj_comPos(m, d)
            np.testing.assert_allclose(d.qpos[lay.qpos], result.joint_pos[k], rtol=0, atol=1e-14)
            np.testing.assert_allclose(d.subtree_com[scene._root_body], result.body[k, :, :3],
                                       atol=1e-12)
            np.testing.assert_allclose(d.ten_length[leg], 1.0, atol=1e-6)
            names = result.joint_names[0]
            if "trunk:qw" in names:
                i = names.index("trunk:qw")
                root = scene._root_body
                np.testing.assert_allclose(d.xquat[root], result.joint_pos[k, :, i:i + 4],
                                           atol=1e-12)
                tilt = 2 * np.arccos(np.clip(np.abs(d.xquat[root, 0]), 0, 1))
                saved_tilt = 2 * np.arccos(np.clip(np.abs(result.joint_pos[k, :, i]), 0, 1))
                np.testing.assert_allclose(tilt, saved_tilt, atol=1e-9)
            if scene._links:  # both leg links drawn: the stance toe on the drawn stance foot
                for j in range(result.groups):
                    toes = [d.site_xpos[m.site(f"biped{j}/leg_{s}_toe").id] for s in "ab"]
                    foot = d.site_xpos[scene._foot_site[j]]
                    assert min(np.linalg.norm(t - foot) for t in toes) < 1e-6
        image = scene.render(float(result.t[result.t.size // 2]))
    assert image.std() > 20.0


def test_links_are_drawn_for_a_model_with_leg_links():
    """The legs model's links are visible geoms; its stance tendon line is not drawn over them."""
    from mjbridge.render import Scene

    result = mjbridge.simulate(_scenario("legs", duration=1.0))
    with Scene(result, W, H) as scene:
        m = scene.model
        assert m.geom_rgba[m.geom("biped0/leg_a_link").id, 3] > 0.5
        assert m.tendon_rgba[m.tendon("biped0/leg").id, 3] == 0.0
