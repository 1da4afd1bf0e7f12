"""The learned body model: against the step-by-step reference, determinism, persistence."""

from __future__ import annotations

import hashlib
import json
import os
import stat
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import reference as ref
from reference import assert_models_equal, model_arrays_equal
from surereach import BodyModel, LearningParams, PlanarArm, SurereachError, learn
from surereach import model_file
import surereach as sr
from surereach.body import FORMAT_VERSION

# -- the whole learning loop against the reference -------------------------------------


def assert_matches_reference(model: BodyModel, r) -> None:
    def same_net(net, rn):
        assert np.array_equal(net.nodes, rn.nodes)
        assert np.array_equal(net.edges, rn.edges)
        assert np.array_equal(net.motor_codes, rn.motor_codes)
        assert np.array_equal(net.edge_counts, rn.edge_counts)

    assert model.arm.point_names == r["names"]
    same_net(model.posture_net, r["posture"])
    n_p = model.posture_net.n_nodes
    for name in r["names"]:
        net = model.location_nets[name]
        same_net(net, r["locations"][name])
        m, rm = model.mappings[name], r["mappings"][name]
        assert np.array_equal(m.dense(net.n_nodes), rm.dense(n_p, net.n_nodes)), name
        assert np.array_equal(m.decay_n[:n_p], rm.decay_vector(n_p)), name
    st = model._trace.state()
    assert [(int(i), float(v)) for i, v in zip(st["idx"], st["val"])] == [tuple(e) for e in r["trace"].active]
    assert np.array_equal(model._babbler.posture, r["babbler"].posture)
    assert np.array_equal(model._babbler.command, r["babbler"].command)


REFERENCE_CASES = [
    pytest.param((1.0, 0.8, 0.6), {}, 3000, id="3joints-winner-trace"),
    pytest.param((1.0, 0.8, 0.6), {"location_activity": "trace", "decay_count": "updates"}, 3000,
                 id="3joints-loctrace-updates"),
    pytest.param((1.0, 0.8, 0.6), {"location_activity": "trace", "max_weights": 5, "lam": 0.3,
                                   "weight_floor": 0.01}, 3000, id="3joints-loctrace-fullrows"),
    pytest.param((1.0, 0.7), {"location_activity": "trace", "theta_p": 0.2, "theta_l": 0.1}, 3000,
                 id="2joints-loctrace-trace"),
    pytest.param((1.0, 0.8, 0.6, 0.4, 0.3), {"decay_count": "updates"}, 3000, id="5joints-winner-updates"),
    pytest.param((1.0, 0.8, 0.6), {"alpha_recovery": 0.5}, 3000, id="3joints-recovery"),
    pytest.param((1.0, 0.8, 0.6), {"alpha_recovery": 1.0, "location_activity": "trace"}, 3000,
                 id="3joints-recovery-loctrace"),
]


@pytest.mark.parametrize("lengths,changes,steps", REFERENCE_CASES)
def test_learning_equals_step_by_step_reference(lengths, changes, steps):
    arm = PlanarArm(lengths)
    params = LearningParams(**changes)
    model = BodyModel(arm, params, seed=11)
    # chunked, against one interleaved run; stages in threads, then one after the other
    model.learn_more(1000, threads=2).learn_more(steps - 1000, threads=1)
    r = ref.reference_learn(arm, params, 11, steps)
    assert model.posture_net.n_nodes > 100 and model.location_net.n_nodes > 20
    assert_matches_reference(model, r)


# -- determinism -----------------------------------------------------------------------


def test_same_seed_same_model_different_seed_different_model():
    a = learn(steps=5000, seed=7, progress=False)
    b = learn(steps=5000, seed=7, progress=False)
    assert_models_equal(a, b)
    c = learn(steps=5000, seed=8, progress=False)
    assert not model_arrays_equal(a, c)
    assert not np.array_equal(a.posture_net.nodes[:50], c.posture_net.nodes[:50])


@pytest.mark.parametrize("params", [LearningParams(), LearningParams(location_activity="trace")])
def test_learning_in_chunks_equals_learning_at_once(params):
    whole = BodyModel(params=params, seed=3).learn_more(10_000)
    halves = BodyModel(params=params, seed=3).learn_more(5_000).learn_more(5_000)
    assert_models_equal(whole, halves)
    # across the internal chunk size too, in uneven pieces
    long = BodyModel(params=params, seed=3).learn_more(26_000)
    pieces = BodyModel(params=params, seed=3)
    for n in (1, 12_999, 0, 13_000):
        pieces.learn_more(n)
    assert_models_equal(long, pieces)


@pytest.mark.parametrize("arm,params", [
    (PlanarArm(), LearningParams(location_activity="trace")),
    (PlanarArm((0.5,) * 5, joint_limits=[(-2.0, 2.0)] * 5), LearningParams(theta_p=0.5, decay_count="updates")),
], ids=["3joints", "5joints"])
def test_any_number_of_threads_gives_the_same_model(arm, params):
    one = BodyModel(arm, params, seed=5).learn_more(26_000, threads=1)
    for threads in (2, 7):
        assert_models_equal(one, BodyModel(arm, params, seed=5).learn_more(26_000, threads=threads))


def test_a_failing_stage_stops_learning_with_its_error(monkeypatch):
    model = BodyModel(seed=0).learn_more(100)
    net = model.location_nets["wrist"]

    def broken(X, motor=None):
        raise SurereachError("wrist broke")

    monkeypatch.setattr(net, "partial_fit", broken)
    with pytest.raises(SurereachError, match="wrist broke"):
        model.learn_more(100, threads=2)
    assert model.steps == 100
    for bad in (0, -1, 1.5, "2"):
        with pytest.raises(SurereachError, match="threads"):
            model.learn_more(10, threads=bad)


def test_progress_callback_sees_every_step():
    seen = []
    BodyModel(seed=0).learn_more(45_000, progress=seen.append)
    assert sum(seen) == 45_000 and all(n > 0 for n in seen)


def test_fresh_process_gives_the_same_model(tmp_path):
    code = ("import hashlib, numpy as np, surereach\n"
            "m = surereach.learn(steps=4000, seed=5, progress=False)\n"
            "print(m.fingerprint())\n"
            "m.save(r'%s')\n" % (tmp_path / "child.npz"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    child_digest = out.stdout.strip().splitlines()[-1]
    here = learn(steps=4000, seed=5, progress=False)
    assert child_digest == here.fingerprint()
    # and independently of the package's own checksum: hash the saved file's arrays
    def digest(path):
        h = hashlib.sha256()
        with np.load(path, allow_pickle=False) as z:
            for k in sorted(z.files):
                if k != "__meta__":
                    h.update(k.encode())
                    h.update(np.ascontiguousarray(z[k]).tobytes())
        return h.hexdigest()
    here.save(tmp_path / "here.npz")
    assert digest(tmp_path / "child.npz") == digest(tmp_path / "here.npz")


# -- growth ----------------------------------------------------------------------------


def test_networks_grow_monotonically_to_hundreds_of_nodes():
    model = BodyModel(seed=0)
    sizes = []
    for _ in range(10):
        model.learn_more(2_000)
        sizes.append((model.posture_net.n_nodes, model.location_net.n_nodes))
    posture = [s[0] for s in sizes]
    hand = [s[1] for s in sizes]
    assert all(b >= a for a, b in zip(posture, posture[1:]))
    assert all(b >= a for a, b in zip(hand, hand[1:]))
    assert posture[-1] > posture[4] > posture[0]             # not saturated after 20k steps
    assert 400 <= posture[-1] <= 2500                        # hundreds (about 1,150)
    assert 150 <= hand[-1] <= 600                            # about 300
    for name, net in model.location_nets.items():            # every space grows
        assert net.n_nodes > 20, name
    # a smaller threshold makes a larger network
    finer = BodyModel(params=LearningParams(theta_p=0.3), seed=0).learn_more(20_000)
    assert finer.posture_net.n_nodes > 1.5 * posture[-1]


def test_summary_describes_the_model(small_model):
    s = small_model.summary()
    assert s["steps"] == 3000 and s["seed"] == 1 and s["format_version"] == FORMAT_VERSION
    assert s["networks"]["posture"]["nodes"] == small_model.posture_net.n_nodes
    assert s["networks"]["location:hand"]["edges"] == small_model.location_net.n_edges
    assert set(s["mappings"]) == {"elbow", "wrist", "hand"}
    assert s["mappings"]["hand"]["weights"] == small_model.mapping.nnz > 0
    assert 0 < s["mappings"]["hand"]["density"] <= 1
    json.dumps(s)                                            # plain data
    assert "steps=3000" in repr(small_model)


def test_constructor_validation():
    with pytest.raises(SurereachError, match="PlanarArm"):
        BodyModel(arm="arm")
    with pytest.raises(SurereachError, match="LearningParams"):
        BodyModel(params={"theta_p": 0.4})
    for seed in (-1, 1.5, True, "0"):
        with pytest.raises(SurereachError, match="seed"):
            BodyModel(seed=seed)
    for steps in (-5, 2.0, None):
        with pytest.raises(SurereachError, match="steps"):
            BodyModel().learn_more(steps)


# -- persistence -----------------------------------------------------------------------


@pytest.mark.parametrize("arm,params", [
    (PlanarArm(), LearningParams()),
    (PlanarArm([1.0, 0.5]), LearningParams(location_activity="trace", decay_count="updates")),
])
def test_save_load_learn_more_equals_uninterrupted(tmp_path, arm, params):
    a = BodyModel(arm, params, seed=4).learn_more(5_000)
    path = a.save(tmp_path / "m.npz")
    b = BodyModel.load(path)
    assert_models_equal(a, b)
    assert b.summary() == a.summary()
    assert b.arm == arm and b.params == params and b.seed == 4
    a.learn_more(5_000)
    b.learn_more(5_000)
    assert_models_equal(a, b)
    assert_models_equal(a, BodyModel(arm, params, seed=4).learn_more(10_000))


def test_one_joint_arm_learns_saves_and_loads(tmp_path):
    arm = PlanarArm([1.0])
    m = BodyModel(arm, seed=0).learn_more(3000)
    assert list(m.location_nets) == ["hand"] and m.posture_net.n_nodes > 5
    b = BodyModel.load(m.save(tmp_path / "one.npz"))
    assert_models_equal(m, b)
    assert_matches_reference(m, ref.reference_learn(arm, LearningParams(), 0, 3000))


def test_save_adds_the_suffix_and_roundtrips_a_fresh_model(tmp_path):
    m = BodyModel(seed=2)
    path = m.save(tmp_path / "fresh")
    assert path.name == "fresh.npz" and path.is_file()
    back = BodyModel.load(path)
    assert back.steps == 0 and back.posture_net.n_nodes == 0
    assert_models_equal(back.learn_more(2000), BodyModel(seed=2).learn_more(2000))


def test_saved_file_is_plain_npz(tmp_path, small_model):
    path = small_model.save(tmp_path / "m.npz")
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    assert meta["version"] == FORMAT_VERSION and meta["steps"] == 3000
    assert all(a.dtype != object for a in arrays.values())
    own = small_model._arrays()
    assert arrays.keys() == own.keys()
    assert all(np.array_equal(arrays[k], own[k]) for k in own)
    assert not list(tmp_path.glob("*.tmp"))                 # no temporary file left behind


def test_save_into_a_missing_directory_raises(tmp_path, small_model):
    with pytest.raises(SurereachError, match="does not exist"):
        small_model.save(tmp_path / "nope" / "m.npz")


@pytest.fixture
def saved(tmp_path, small_model):
    return small_model.save(tmp_path / "model.npz")


def rewrite(path, out, meta_changes=None, array_changes=None, checksum=False):
    """A copy of a model file with changes; checksum=True: with the checksum of the
    changed contents (a file consistent in itself, so the checks after it speak)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    meta.update(meta_changes or {})
    arrays.update(array_changes or {})
    if checksum:
        meta["checksum"] = model_file.checksum(arrays, meta)
    np.savez(out, __meta__=np.array(json.dumps(meta)), **arrays)
    return out


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_saved_files_follow_the_umask(tmp_path, small_model, umask, mode):
    old = os.umask(umask)
    try:
        path = small_model.save(tmp_path / "m.npz")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode


def test_load_missing_file(tmp_path):
    with pytest.raises(SurereachError, match="does not exist"):
        BodyModel.load(tmp_path / "missing.npz")


def test_load_text_file(tmp_path):
    p = tmp_path / "notes.npz"
    p.write_text("this is not a model\n")
    with pytest.raises(SurereachError, match="not a readable surereach model file"):
        BodyModel.load(p)


def test_load_plain_npy_file(tmp_path):
    p = tmp_path / "array.npy"
    np.save(p, np.arange(5))
    with pytest.raises(SurereachError, match="surereach model"):
        BodyModel.load(p)


def test_load_npz_without_metadata(tmp_path):
    p = tmp_path / "other.npz"
    np.savez(p, x=np.arange(3))
    with pytest.raises(SurereachError, match="no model metadata"):
        BodyModel.load(p)


def test_load_truncated_file(tmp_path, saved):
    data = saved.read_bytes()
    for cut in (10, len(data) // 2, len(data) - 30):
        p = tmp_path / f"cut{cut}.npz"
        p.write_bytes(data[:cut])
        with pytest.raises(SurereachError, match="not a readable surereach model file"):
            BodyModel.load(p)


def test_load_tampered_arrays_fail_the_checksum(tmp_path, saved, small_model):
    nodes = small_model.posture_net.to_arrays()["nodes"]
    nodes[3, 1] += 1e-9
    p = rewrite(saved, tmp_path / "tampered.npz", array_changes={"posture/nodes": nodes})
    with pytest.raises(SurereachError, match="checksum"):
        BodyModel.load(p)


def test_load_wrong_version(tmp_path, saved):
    p = rewrite(saved, tmp_path / "v2.npz", meta_changes={"version": FORMAT_VERSION + 1})
    with pytest.raises(SurereachError, match="version") as info:
        BodyModel.load(p)
    assert "relearn" in str(info.value)


def test_load_incomplete_metadata(tmp_path, saved):
    with np.load(saved, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    del meta["arm"]
    p = tmp_path / "noarm.npz"
    np.savez(p, __meta__=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(SurereachError, match="arm"):
        BodyModel.load(p)


@pytest.mark.parametrize("field, value", [("lengths", [1.01, 0.42, 0.36]), ("lengths", [1.06, 0.42, 0.31]),
                                          ("joint_limits", [[-2.9, 2.9], [-2.9, 2.9], [-2.0, 2.0]])],
                         ids=["last segment longer", "first segment longer", "a joint's range smaller"])
def test_load_metadata_of_another_arm_with_as_many_joints(tmp_path, saved, small_model, field, value):
    arm = small_model.arm.to_dict()
    assert len(arm[field]) == len(value) and arm[field] != value
    p = rewrite(saved, tmp_path / "other_arm.npz", meta_changes={"arm": {**arm, field: value}}, checksum=True)
    with pytest.raises(SurereachError, match="another arm"):
        BodyModel.load(p)
    # the true arm's file still loads
    same = rewrite(saved, tmp_path / "same_arm.npz", meta_changes={"arm": arm}, checksum=True)
    assert BodyModel.load(same).fingerprint() == small_model.fingerprint()


@pytest.mark.parametrize("change", [{"arm": {"lengths": [1.0, 1.0], "joint_limits": [[-3, 3]] * 2,
                                             "max_step": [0.1] * 2, "noise": 0.005}},
                                    {"params": {"theta_p": 0.4, "max_weights": 10}}])
def test_load_metadata_that_disagrees_with_the_arrays(tmp_path, saved, change):
    # a file consistent in itself (its checksum matches) whose shapes do not fit its metadata
    p = rewrite(saved, tmp_path / "mismatch.npz", meta_changes=change, checksum=True)
    with pytest.raises(SurereachError, match="inconsistent"):
        BodyModel.load(p)


def test_load_flipped_data_byte(tmp_path, saved, small_model):
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as zf:
        info = zf.getinfo("posture/nodes.npy")
    pos = info.header_offset + 30 + len(info.filename) + 200      # inside the node array
    data[pos] ^= 0x01
    p = tmp_path / "flipped.npz"
    p.write_bytes(bytes(data))
    with pytest.raises(SurereachError, match="corrupt|CRC|not a readable"):
        BodyModel.load(p)


def test_any_flipped_header_byte_raises_surereach_error_or_changes_nothing(tmp_path, saved, small_model):
    """A flipped byte in the zip structure (local header or central directory record of
    the first member) is either harmless (the same model loads) or a SurereachError."""
    data = saved.read_bytes()
    cd = data.find(b"PK\x01\x02")
    positions = list(range(0, 64)) + list(range(cd, cd + 64))
    own = small_model._arrays()
    escaped = []
    for pos in positions:
        b = bytearray(data)
        b[pos] ^= 0xFF
        p = tmp_path / "f.npz"
        p.write_bytes(bytes(b))
        try:
            m = BodyModel.load(p)
        except SurereachError:
            continue
        except Exception as exc:                       # noqa: BLE001 - that is the point
            escaped.append((pos, type(exc).__name__, str(exc)[:60]))
            continue
        got = m._arrays()
        assert got.keys() == own.keys() and all(np.array_equal(got[k], own[k]) for k in own), pos
    assert not escaped, f"non-SurereachError exceptions for flipped bytes: {escaped[:5]}"


def test_a_model_file_of_the_old_defaults_loads():
    from pathlib import Path
    m = BodyModel.load(Path(__file__).parent / "data" / "model-0.1-defaults.npz")
    assert m.arm == PlanarArm([1.0, 0.8, 0.6], [(-3.0, 3.0)] * 3, 0.1, 0.005)
    assert (m.params.babble_amplitude, m.params.babble_redraw) == (0.1, 0.2)
    assert m.arm != PlanarArm() and m.params != LearningParams()


def test_a_model_file_of_the_old_defaults_gives_its_old_numbers():
    """surereach 0.1 had another default arm and babbling; its files carry theirs. The numbers
    below were computed by surereach 0.1 (5,000 steps, seed 7; evaluate STD, trial set 3)."""
    from pathlib import Path
    from surereach.evaluation import evaluate
    m = BodyModel.load(Path(__file__).parent / "data" / "model-0.1-defaults.npz")
    # the fingerprint covers the (empty) forward model a format-1 file loads with, in format 3
    assert m.fingerprint() == "1f2b70fcd050ecef575ed8f5cfde5e0743867a06a06d0979bbb8d0f3504f8302"
    r = evaluate(m, "STD", seed=3)
    assert (r["reached"], r["median_steps"]) == (529.0, 174.0)
    assert r["qop"] == pytest.approx(14.710979409431902, rel=1e-12)
    assert r["mean_steps"] == pytest.approx(258.14555765595463, rel=1e-12)
    assert m.learn_more(1000).fingerprint() == "26018a36b3e90100e7978df5f87cd605ca4d77213deb1263df63384f626732df"


# -- a body that changes (learn_more(..., arm=)) ------------------------------------------


def _tool(arm, extra=0.3):
    return PlanarArm(arm.lengths.tolist()[:-1] + [arm.lengths[-1] + extra], arm.joint_limits, arm.max_step, arm.noise)


def _halved(arm, joint=1):
    lim = arm.joint_limits.copy()
    lim[joint] /= 2
    return PlanarArm(arm.lengths, lim, arm.max_step, arm.noise)


def test_change_arm_refuses_what_is_not_the_same_body():
    m = BodyModel(seed=1).learn_more(500)
    with pytest.raises(SurereachError, match="PlanarArm"):
        m.learn_more(10, arm="long arm")
    with pytest.raises(SurereachError, match="3 joints"):
        m.learn_more(10, arm=PlanarArm([1.0, 1.0]))
    before = m.fingerprint()
    m.change_arm(PlanarArm())                   # the same body: nothing changes
    assert m.previous_arms == [] and m.fingerprint() == before


@pytest.mark.parametrize("exploration", ["random", "goal"])
def test_after_a_joint_range_shrinks_no_movement_leaves_it(exploration):
    p = LearningParams(exploration=exploration, **({"explore_every": 500} if exploration == "goal" else {}))
    m = BodyModel(params=p, seed=3).learn_more(6000)
    assert np.abs(m.forward.q_hi[1]) > 2.0            # the old body used the whole range
    new = _halved(m.arm)
    seen = []
    run = m._babbler.run

    def recorded(n):
        out = run(n)
        seen.append(out[0])
        return out

    m._babbler.run = recorded
    m.learn_more(3000, arm=new)
    assert m.arm == new and m.previous_arms == [(6000, PlanarArm())]
    P = np.vstack(seen)
    lo, hi = new.joint_limits[:, 0], new.joint_limits[:, 1]
    assert np.all(P >= lo) and np.all(P <= hi) and P[:, 1].max() > 0.9 * hi[1]
    # reaching keeps to the new range too, though nodes of the old range remain in the graph
    assert np.any(np.abs(m.posture_net.nodes[:, 1]) > hi[1] + 0.3)
    rng = np.random.default_rng(0)
    for k in range(10):
        t = m.reach(new.random_postures(1, rng)[0], new.hand(new.random_postures(1, rng)[0]), seed=k)
        assert np.all(t.postures >= lo) and np.all(t.postures <= hi)


def test_a_tool_widens_the_location_spaces_and_is_learned():
    m = BodyModel(seed=4).learn_more(8000)
    old_reach = m.arm.reach
    tool = _tool(m.arm)
    m.learn_more(8000, arm=tool)
    assert np.allclose(m.location_bounds, [[-tool.reach, tool.reach]] * 2)
    far = np.linalg.norm(m.location_net.nodes, axis=1)
    assert far.max() > old_reach + 0.15                # the hand went where it never could
    # learn_more(arm=) is change_arm, then learn_more
    again = BodyModel(seed=4).learn_more(8000)
    again.change_arm(tool)
    again.learn_more(8000)
    assert again.fingerprint() == m.fingerprint()


def test_a_changed_body_saves_loads_and_continues_identically(tmp_path):
    p = LearningParams(exploration="curiosity", explore_every=400, alpha_recovery=0.5)
    m = BodyModel(params=p, seed=5).learn_more(2000).learn_more(1000, arm=_tool(PlanarArm()))
    m.learn_more(1000, arm=_halved(m.arm, 0))
    loaded = BodyModel.load(m.save(tmp_path / "changed.npz"))
    assert loaded.previous_arms == m.previous_arms and loaded.arm == m.arm
    assert loaded.fingerprint() == m.fingerprint()
    assert loaded.learn_more(1500).fingerprint() == m.learn_more(1500).fingerprint()
    # previous arms that do not fit are refused
    for bad in ([{"until": 10}], [{"until": -1, "arm": PlanarArm().to_dict()}], "tool",
                [{"until": 10, "arm": PlanarArm([1.0, 1.0]).to_dict()}]):
        f = rewrite(tmp_path / "changed.npz", tmp_path / "bad.npz", meta_changes={"previous_arms": bad}, checksum=True)
        with pytest.raises(SurereachError, match="previous"):
            BodyModel.load(f)


def test_unchanged_models_keep_their_files():
    """A model that never changed body, explores randomly and has no recovery stores exactly the
    metadata it stored before these options existed."""
    meta = BodyModel(seed=0).learn_more(100)._meta()
    assert "previous_arms" not in meta
    assert set(meta["params"]) == {"theta_p", "theta_l", "eps_p", "eps_l", "alpha", "lam", "alpha_decay",
                                   "decay_count", "location_activity", "trace_cutoff", "weight_floor",
                                   "max_weights", "babble_amplitude", "babble_redraw"}


def _recorded(arm, params, seed, steps):
    """A model learned by babbling, with the babbler's postures and commands recorded."""
    m = sr.BodyModel(arm, params, seed)
    log = []
    run = m._babbler.run

    def recording(n):
        out = run(n)
        log.append(out)
        return out
    m._babbler.run = recording
    m.learn_more(steps)
    return m, np.concatenate([p for p, _ in log]), np.concatenate([c for _, c in log])


def _learned_arrays(m):
    return {k: v for k, v in m._arrays().items() if not k.startswith("babbler/")}


@pytest.mark.parametrize("arm", [sr.PlanarArm(), "pusher"])
def test_learning_from_a_recorded_sequence_is_learning_by_babbling(arm):
    if arm == "pusher":
        pytest.importorskip("mujoco")
        arm = sr.arms.pusher()
    params = sr.LearningParams.for_arm(arm)
    babbled, P, C = _recorded(arm, params, 4, 45_000)
    whole = sr.BodyModel(arm, params, seed=9).learn_from(P, arm.forward(P), C)
    chunked = sr.BodyModel(arm, params, seed=9)
    for a, b in ((0, 7_000), (7_000, 30_001), (30_001, 45_000)):
        chunked.learn_from(P[a:b], arm.forward(P[a:b]), C[a:b], threads=1)
    want = _learned_arrays(babbled)
    for m in (whole, chunked):
        got = _learned_arrays(m)
        assert got.keys() == want.keys() and m.steps == babbled.steps
        for k in want:
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    # default commands: each step's posture change, across calls too (many calls, so some
    # call's first step crosses an edge whose motor code it enters)
    a = sr.BodyModel(arm, params)
    for k in range(0, 6000, 25):
        a.learn_from(P[k:k + 25], arm.forward(P[k:k + 25]), threads=1)
    b = sr.BodyModel(arm, params).learn_from(P[:6000], arm.forward(P[:6000]))
    assert a.fingerprint() == b.fingerprint()


def test_learn_from_refuses_bad_records_in_one_line():
    m = sr.BodyModel()
    q = m.arm.random_postures(10, np.random.default_rng(0))
    for args, match in [((q, m.arm.forward(q)[:, :2]), r"points must have shape \(10, 3, 2\)"),
                        ((q, m.arm.forward(q), q[:5]), "commands must have the shape of the postures"),
                        ((q[:, :2], m.arm.forward(q)), "postures must have 3 joint angles"),
                        ((q + 10.0, m.arm.forward(q)), "outside the joint limits")]:
        with pytest.raises(sr.SurereachError, match=match):
            m.learn_from(*args)
