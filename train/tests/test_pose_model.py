"""The network: shapes, streaming == sequence, GCN sign, fusion gate, rotations, losses."""

import numpy as np
import pytest
import torch

from train.layout import ACC, DIST, N_REDUCED, PAIRS, PAIRS_OF_SENSOR, REDUCED_JOINTS
from train.model import (DAGCN, DistanceGraphConv, ModelConfig, Multilateration, cross, forward_kinematics, UIPModel, distance_aware_loss, accumulated_velocity_loss,
                         distance_pull, edge_inputs, pairwise_distances, rot6d_to_rotmat, rotmat_to_quat_wxyz,
                         perturbed_truth, split_input, warm_start)
from train.rotations import axis_angle_to_rotmat, rotmat_to_quat_wxyz as np_rotmat_to_quat
from train.tests.conftest import tiny_model

KINDS = ("uip", "imu_only", "no_gcn")


def as_input(clip, frames=None):
    return torch.tensor(clip["model_input"][:frames])[None]  # (1, T, 87)


@pytest.mark.parametrize("kind", KINDS)
def test_output_and_state_shapes(kind):
    torch.manual_seed(0)
    model = UIPModel(ModelConfig(kind=kind)).eval()  # real sizes
    x = torch.randn(2, 5, 87)
    with torch.no_grad():
        out, state = model(x)
    assert out["p_lstm"].shape == out["p_fused"].shape == (2, 5, 5, 3)
    assert (out["p_gcn"] is not None) == (kind == "uip")
    assert out["rot_reduced"].shape == (2, 5, N_REDUCED, 3, 3)
    assert out["rot_local"].shape == (2, 5, 24, 3, 3)
    assert out["contact_prob"].shape == (2, 5, 2) and out["root_pos"].shape == (2, 5, 3)
    assert {k: tuple(v.shape) for k, v in state.items()} == model.state_spec(2)
    assert model.state_spec(1)["pos_h"] == (2, 1, 256)
    # Predicted rotations are proper rotations.
    r = out["rot_reduced"]
    assert torch.allclose(r @ r.transpose(-1, -2), torch.eye(3).expand_as(r), atol=1e-5)
    assert torch.allclose(torch.linalg.det(r), torch.ones(r.shape[:-2]), atol=1e-5)


def sequence_and_stream(model, x):
    """The model over x at once, and frame by frame with the state passed along."""
    with torch.no_grad():
        seq, seq_state = model(x)
        state, frames = model.initial_state(1), []
        for t in range(x.shape[1]):
            o, state = model(x[:, t:t + 1], state)
            frames.append(o)
    return seq, seq_state, frames, state


@pytest.mark.parametrize("kind", KINDS)
def test_streaming_equals_sequence(kind, clip):
    # float64: the check is about semantics (state handling), not float32 rounding, which
    # the 6D -> matrix orthogonalisation of an untrained net amplifies to ~1e-5.
    model = tiny_model(kind).double()
    x = as_input(clip, 60).double()
    x[0, 30:45, DIST.start + 3] = float("nan")  # a pair without measurements for a while
    seq, seq_state, frames, state = sequence_and_stream(model, x)
    for key in ("p_lstm", "p_fused", "rot_local", "contact_prob", "root_delta", "root_pos"):
        stream = torch.cat([f[key] for f in frames], 1)
        assert torch.allclose(seq[key], stream, atol=1e-10), f"{key}: {float((seq[key] - stream).abs().max())}"
    for k in seq_state:
        assert torch.allclose(seq_state[k], state[k], atol=1e-10), k


def test_gcn_output_can_be_negative():
    torch.manual_seed(0)
    gcn = DAGCN(ModelConfig(gcn_hidden=16))
    p = gcn(torch.randn(4, 10, 6, 9), torch.rand(4, 10, 15))
    assert (p < 0).any() and (p > 0).any()  # a BatchNorm+ReLU output layer would give p >= 0 only
    # And it can learn a target that is negative everywhere.
    opt = torch.optim.Adam(gcn.parameters(), lr=1e-2)
    ori, e = torch.randn(8, 6, 9)[:, None], torch.rand(8, 1, 15)
    for _ in range(60):
        loss = (gcn(ori, e) + 0.5).pow(2).mean()
        opt.zero_grad(); loss.backward(); opt.step()
    assert (gcn(ori, e) < 0).all()


def test_fusion_weight_uses_each_sensors_own_acceleration(clip):
    model = tiny_model("uip")
    x = as_input(clip)
    with torch.no_grad():
        out, _ = model(x)
    # The gate equals Eq. 8 on the causal mean of the shard's own-sensor |a| (acc_mag, leaves).
    w_len = model.cfg.gate_window
    mag = np.concatenate([np.zeros((w_len - 1, 5)), clip["acc_mag"][:, :5]])
    mean = np.stack([mag[t:t + w_len].mean(0) for t in range(len(clip["acc_mag"]))])
    expect = np.clip((mean - 2.0) / 6.0, 0.0, 1.0)
    assert np.abs(out["gate"][0].numpy() - expect).max() < 1e-4
    # Stilling the left-wrist node (own world acceleration 0 for 10 frames: the input holds
    # a_lw - a_root, so set it to -a_root) moves the left wrist's weight and no other leaf's.
    x2 = x.clone()
    x2[0, 50:60, ACC.start:ACC.start + 3] = -x[0, 50:60, ACC.start + 15:ACC.start + 18]
    with torch.no_grad():
        out2, _ = model(x2)
    changed = (out2["gate"] - out["gate"]).abs().amax((0, 1))  # (5,)
    assert changed[0] > 0.1 and torch.all(changed[1:] == 0)


def test_fusion_picks_branch_by_acceleration():
    model = tiny_model("uip")
    x = torch.zeros(1, 40, 87)
    x[..., 18:72] = torch.eye(3).flatten().repeat(6)  # identity orientations
    x[..., DIST] = 0.8
    for acc, branch in ((1.0, "p_gcn"), (9.0, "p_lstm")):
        x[..., ACC] = 0.0
        x[..., ACC.start:ACC.start + 15] = torch.tensor([acc, 0, 0]).repeat(5)  # every leaf at |a| = acc
        with torch.no_grad():
            out, _ = model(x)
        last = slice(model.cfg.gate_window, None)  # once the causal window has filled
        assert torch.allclose(out["p_fused"][:, last], out[branch][:, last], atol=1e-6), branch


@pytest.mark.parametrize("kind", KINDS)
def test_model_is_causal(kind, clip):
    model = tiny_model(kind)
    x = as_input(clip, 80)
    x2 = x.clone()
    x2[0, 50:] = torch.randn_like(x2[0, 50:]) * 5  # change the future only
    with torch.no_grad():
        a, _ = model(x)
        b, _ = model(x2)
    for key in ("p_fused", "rot_local", "contact_prob", "root_pos") + (("gate",) if kind == "uip" else ()):
        assert torch.equal(a[key][:, :50], b[key][:, :50]), key
        assert not torch.equal(a[key][:, 50:], b[key][:, 50:]), key


@pytest.mark.parametrize("kind", KINDS)
def test_missing_node_distances_give_finite_outputs(kind, clip):
    x = as_input(clip, 30).clone()
    x[0, :, [DIST.start + k for k in PAIRS_OF_SENSOR[1]]] = float("nan")
    with torch.no_grad():
        out, state = tiny_model(kind)(x)
    assert all(torch.isfinite(out[k]).all() for k in ("p_fused", "rot_local", "root_pos"))
    assert all(torch.isfinite(v).all() for v in state.values())


def test_rotation_conversions_match_numpy_including_half_turns():
    rng = np.random.default_rng(0)
    aa = rng.normal(size=(64, 3))
    aa[:4] = np.array([[np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, np.pi / np.sqrt(2), np.pi / np.sqrt(2)]])
    m = axis_angle_to_rotmat(aa)
    q_t = rotmat_to_quat_wxyz(torch.tensor(m, dtype=torch.float64)).numpy()
    q_n = np_rotmat_to_quat(m)
    same = np.minimum(np.abs(q_t - q_n).max(-1), np.abs(q_t + q_n).max(-1))  # q and -q are one rotation
    assert same.max() < 1e-9
    six = torch.tensor(m[..., :, :2].transpose(0, 2, 1).reshape(-1, 6))  # first two columns
    assert np.abs(rot6d_to_rotmat(six).numpy() - m).max() < 1e-9


def test_graph_friendly_forms_compute_their_plain_definitions():
    """The step's building blocks are written for few ONNX nodes (model.py says how); each
    must still compute what it stands for: cross products, forward kinematics of any joint
    subset, one DA-GCN layer (Eq. 6-7 as written) and the multilateration's momentum steps."""
    from train.body.skeleton import forward_kinematics as np_forward_kinematics, load_body
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(500, 3, generator=gen, dtype=torch.float64), torch.randn(500, 3, generator=gen, dtype=torch.float64)
    assert torch.allclose(cross(a, b), torch.linalg.cross(a, b), atol=1e-12)
    body = load_body()
    local = rot6d_to_rotmat(torch.randn(3, 7, 24, 6, generator=gen, dtype=torch.float64))
    rot_np, pos_np = np_forward_kinematics(local.numpy(), body)
    for joints in (None, (10, 11), (0, 3, 6, 15), (13, 14, 16, 17), (20, 4, 0)):
        rot, pos = forward_kinematics(local, torch.tensor(body.offsets_m), joints)
        pick = list(range(24)) if joints is None else list(joints)
        assert np.abs(rot.numpy() - rot_np[..., pick, :, :]).max() < 1e-12
        assert np.abs(pos.numpy() - pos_np[..., pick, :]).max() < 1e-12
    layer = DistanceGraphConv(9, 5).double()
    with torch.no_grad():
        for p in (layer.m, layer.a, layer.b, layer.bias):
            p.copy_(torch.randn(p.shape, generator=gen, dtype=torch.float64))
        h = torch.randn(2, 4, 6, 9, generator=gen, dtype=torch.float64)
        e = torch.rand(2, 4, 6, 6, generator=gen, dtype=torch.float64)
        e = 0.5 * (e + e.transpose(-1, -2)) * (1 - torch.eye(6, dtype=e.dtype)) + torch.eye(6, dtype=e.dtype)
        c = layer.a * e + layer.b
        c = 0.5 * (c + c.transpose(-1, -2))
        own = (c * torch.eye(6, dtype=c.dtype)).sum(-1, keepdim=True)
        plain = own * layer.m * (h @ layer.w[0]) + (c * (1 - torch.eye(6, dtype=c.dtype))) @ (layer.m * (h @ layer.w[1])) + layer.bias
        assert torch.allclose(layer(h, e), plain, atol=1e-12)
    geo = Multilateration(ModelConfig(geo_steps=7, geo_prior_weight=0.3)).double()
    with torch.no_grad():
        geo.log_w.copy_(torch.randn(5, generator=gen, dtype=torch.float64))
        prior = 0.5 * torch.randn(2, 4, 5, 3, generator=gen, dtype=torch.float64)
        dist = torch.rand(2, 4, 15, generator=gen, dtype=torch.float64) + 0.3
        dist[0, 1, 3] = float("nan")
        w, s = geo.log_w.exp()[:, None], geo.incidence.double()
        ok = torch.isfinite(dist)[..., None]
        d = torch.where(ok, dist[..., None], torch.zeros_like(dist[..., None]))
        p = y = prior
        for _ in range(7):  # gradient steps with momentum, as the class docstring says
            diff = s @ y
            length = diff.norm(dim=-1, keepdim=True)
            pull = s.T @ ((d - length) * ok / length * diff)
            nxt = y + (pull - w * (y - prior)) / (5.0 + w)
            y, p = nxt + geo.MOMENTUM * (nxt - p), nxt
        assert torch.allclose(geo(prior, dist), p, atol=1e-8)


def test_rot6d_is_orthonormal_in_float32_for_nearly_parallel_columns():
    # An untrained net's two columns can be a hair from parallel; one Gram-Schmidt pass
    # then left b1.b2 ~ 1e-5 in float32 (CI failed on it) and the rotation improper.
    torch.manual_seed(0)
    a1 = torch.randn(4096, 3)
    a2 = a1 + 1e-3 * torch.randn(4096, 3)  # ~0.06 degrees apart
    r = rot6d_to_rotmat(torch.cat([a1, a2], -1))
    assert float((r.transpose(-1, -2) @ r - torch.eye(3)).abs().max()) < 1e-6
    assert float((torch.linalg.det(r) - 1).abs().max()) < 1e-6


def test_distance_aware_loss_is_zero_for_exact_positions():
    p = torch.randn(2, 3, 5, 3)
    d = pairwise_distances(p)
    assert float(distance_aware_loss(p, p, d, 0.01)) < 1e-5
    assert float(distance_aware_loss(p, 2 * p, d, 0.01)) < 1e-5  # the cosine term ignores scale...
    assert float(distance_aware_loss(2 * p, p, d, 0.01)) > 1e-3  # ...the distance term does not
    d_nan = d.clone(); d_nan[..., 3] = float("nan")
    assert torch.isfinite(distance_aware_loss(p, p, d_nan, 0.01))


def test_accumulated_velocity_loss_weighs_bias_over_noise():
    v = torch.zeros(1, 54, 3)
    bias = accumulated_velocity_loss(v + torch.tensor([0.1, 0.0, 0.0]), v)
    assert float(accumulated_velocity_loss(v, v)) == 0.0
    # A constant error of 0.1 over n frames sums to 0.1 n: (0.1 n)^2 / n = 0.01 n, averaged over n = 1, 3, 9, 27.
    assert abs(float(bias) - 0.01 * np.mean([1, 3, 9, 27])) < 1e-6


def test_gcn_prior_streams_like_the_sequence_and_reads_the_lstm_estimate(clip):
    """gcn_prior: the GCN corrects the LSTM's positions. Streaming still equals the
    sequence, the GCN output depends on that estimate, and no GCN gradient reaches the LSTM."""
    model = tiny_model("uip", gcn_prior=True).double()
    x = as_input(clip, 40).double()
    seq, _, frames, _ = sequence_and_stream(model, x)
    assert torch.allclose(seq["rot_local"], torch.cat([f["rot_local"] for f in frames], 1), atol=1e-10)
    _, ori, dist = split_input(x)
    e, p = edge_inputs(dist), seq["p_lstm"]
    with torch.no_grad():
        assert torch.allclose(model.gcn(ori, e, p, dist), seq["p_gcn"])
        assert not torch.allclose(model.gcn(ori, e, p + 0.5, dist), seq["p_gcn"])
        assert not torch.allclose(model.gcn(ori, e, p, dist * 1.2), seq["p_gcn"])  # the distances count
    out, _ = model(x)
    out["p_gcn"].sum().backward()
    assert all(q.grad is None or q.grad.abs().max() == 0 for q in model.pos_lstm.parameters())


def test_multilateration_fits_the_estimate_to_the_distances(clip):
    """From a noisy estimate, the fitted leaves match exact distances and sit closer to the
    truth (the distances fix the shape, not its rotation about the pelvis, which stays the
    estimate's); a missing node's distances (NaN) leave finite positions; UIP with it
    streams like the sequence."""
    gen = torch.Generator().manual_seed(0)
    true = torch.tensor(clip["leaf_pos_root"][None] / clip["distance_normaliser_m"][None, :, None, None])
    dist = pairwise_distances(true)
    noisy = true + 0.1 * torch.randn(true.shape, generator=gen, dtype=true.dtype)
    geo = Multilateration(ModelConfig(geo_steps=20, geo_prior_weight=0.05)).double()
    with torch.no_grad():
        fitted = geo(noisy, dist)
        assert (pairwise_distances(fitted) - dist).abs().mean() < 0.1 * (pairwise_distances(noisy) - dist).abs().mean()
        assert (fitted - true).norm(dim=-1).mean() < 0.6 * (noisy - true).norm(dim=-1).mean()
        d = dist.clone()
        d[..., list(PAIRS_OF_SENSOR[1])] = float("nan")
        assert torch.isfinite(geo(noisy, d)).all()
    model = tiny_model("uip", gcn_prior=True, geo_steps=5).double()
    x = as_input(clip, 40).double()
    seq, _, frames, _ = sequence_and_stream(model, x)
    assert torch.allclose(seq["rot_local"], torch.cat([f["rot_local"] for f in frames], 1), atol=1e-10)
    assert seq["p_geo"] is not None and not torch.allclose(seq["p_geo"], seq["p_lstm"])


def test_smoothed_correction_streams_like_the_sequence_and_is_the_causal_weighted_mean(clip):
    """corr_smoothing: P_s - P_t is the alpha^age-weighted mean of the last W raw corrections
    (zeros before the start), the same streamed frame by frame; the decoder without
    distances reads none."""
    model = tiny_model("uip", gcn_prior=True, corr_smoothing=0.8, corr_window=6, decoder_distances=False).double()
    assert model.decoder.inp.weight.shape[1] == 15 + 72 and model.state_spec(1)["corr_hist"] == (1, 5, 15)
    x = as_input(clip, 40).double()
    seq, seq_state, frames, state = sequence_and_stream(model, x)
    for key in ("p_gcn", "rot_local", "root_pos"):
        assert torch.allclose(seq[key], torch.cat([f[key] for f in frames], 1), atol=1e-10), key
    assert torch.allclose(seq_state["corr_hist"], state["corr_hist"], atol=1e-12)
    _, ori, dist = split_input(x)
    with torch.no_grad():
        raw = model.gcn(ori, edge_inputs(dist), seq["p_lstm"], dist) - seq["p_lstm"]  # (1, T, 5, 3)
    w = 0.8 ** torch.arange(5, -1, -1, dtype=torch.float64)
    padded = torch.cat([torch.zeros(1, 5, 5, 3, dtype=torch.float64), raw], 1)
    t = 20
    expect = (w[:, None, None] * padded[0, t:t + 6]).sum(0) / w.sum()
    assert torch.allclose(seq["p_gcn"][0, t] - seq["p_lstm"][0, t], expect, atol=1e-10)




def test_leaf_smoothing_low_passes_the_distances_correction_and_streams_like_the_sequence(clip):
    """leaf_smoothing (UIP, after training): the positions the decoder and the limbs read are
    P_t plus the alpha^age-weighted mean of the last W corrections P_fused - P_t (zeros before
    the start), the same streamed frame by frame; the weights are the unsmoothed model's."""
    torch.manual_seed(0)
    raw = tiny_model("uip", gcn_prior=True, geo_steps=3, limb_ik=1.0).double()
    smooth = UIPModel(ModelConfig(**{**raw.cfg.__dict__, "leaf_smoothing": 0.7, "leaf_window": 6})).double().eval()
    smooth.load_state_dict(raw.state_dict())
    assert smooth.state_spec(1)["leaf_hist"] == (1, 5, 15) and "leaf_hist" not in raw.state_spec(1)
    x = as_input(clip, 40).double()
    seq, seq_state, frames, state = sequence_and_stream(smooth, x)
    for key in ("p_read", "rot_local", "root_pos"):
        assert torch.allclose(seq[key], torch.cat([f[key] for f in frames], 1), atol=1e-10), key
    assert torch.allclose(seq_state["leaf_hist"], state["leaf_hist"], atol=1e-12)
    with torch.no_grad():
        ref, _ = raw(x)
    assert torch.equal(ref["p_read"], ref["p_fused"]) and torch.equal(seq["p_fused"], ref["p_fused"])
    corr = torch.cat([torch.zeros(1, 5, 5, 3, dtype=torch.float64), ref["p_fused"] - ref["p_lstm"]], 1)
    w = 0.7 ** torch.arange(5, -1, -1, dtype=torch.float64)
    for t in (2, 20):  # before and after the window fills
        expect = ref["p_lstm"][0, t] + (w[:, None, None] * corr[0, t:t + 6]).sum(0) / w.sum()
        assert torch.allclose(seq["p_read"][0, t], expect, atol=1e-10)
    jerk = lambda p: (p[:, 3:] - 3 * p[:, 2:-1] + 3 * p[:, 1:-2] - p[:, :-3]).norm(dim=-1).mean()  # noqa: E731
    assert jerk(seq["p_read"] - seq["p_lstm"]) < 0.5 * jerk(ref["p_fused"] - ref["p_lstm"])
    assert not torch.allclose(seq["rot_local"], ref["rot_local"])  # the limbs and the decoder read it
    with torch.no_grad():  # positions given from outside (evaluate's true ones) are read as they are
        given, _ = smooth(x, decoder_input=lambda est: est + 0.1)
    assert torch.allclose(given["p_read"], ref["p_fused"] + 0.1, atol=1e-12)


@pytest.mark.parametrize("kind", ["imu_only", "uip"])
def test_pose_smoothing_streams_like_the_sequence_and_low_passes_the_rotations(kind, clip):
    """pose_smoothing: each output rotation is Gram-Schmidt of the alpha^age-weighted mean of
    the last W unsmoothed rotations' first two columns (the zero history before the start
    only scales those means), the same streamed frame by frame, and the rotations jerk less."""
    torch.manual_seed(0)
    raw = tiny_model(kind).double()
    smooth = UIPModel(ModelConfig(**{**raw.cfg.__dict__, "pose_smoothing": 0.5, "pose_window": 8})).double().eval()
    smooth.load_state_dict(raw.state_dict())
    assert smooth.state_spec(1)["pose_hist"] == (1, 7, 6 * N_REDUCED) and "pose_hist" not in raw.state_spec(1)
    x = as_input(clip, 50).double()
    seq, seq_state, frames, state = sequence_and_stream(smooth, x)
    for key in ("rot_local", "root_pos"):
        assert torch.allclose(seq[key], torch.cat([f[key] for f in frames], 1), atol=1e-10), key
    assert torch.allclose(seq_state["pose_hist"], state["pose_hist"], atol=1e-12)
    with torch.no_grad():
        ref, _ = raw(x)
    cols = torch.cat([ref["rot_reduced"][..., 0], ref["rot_reduced"][..., 1]], -1)[0]  # (T, 15, 6)
    w = 0.5 ** torch.arange(7, -1, -1, dtype=torch.float64)
    smoothed = seq["rot_local"][:, :, list(REDUCED_JOINTS)]  # the output; rot_reduced stays the decoder's (its loss)
    assert torch.equal(seq["rot_reduced"], ref["rot_reduced"])
    for t in (0, 3, 30):  # before and after the window fills
        past = cols[max(0, t - 7):t + 1]
        mean = (w[-len(past):, None, None] * past).sum(0)
        assert torch.allclose(smoothed[0, t], rot6d_to_rotmat(mean), atol=1e-10), t
    r = smoothed
    assert torch.allclose(r @ r.transpose(-1, -2), torch.eye(3, dtype=r.dtype).expand_as(r), atol=1e-10)
    jerk = lambda rot: (rot[:, 3:] - 3 * rot[:, 2:-1] + 3 * rot[:, 1:-2] - rot[:, :-3]).norm(dim=(-1, -2)).mean()
    assert jerk(smoothed) < 0.7 * jerk(ref["rot_reduced"])


@pytest.mark.parametrize("kind", ["uip", "no_gcn", "imu_only"])
def test_warm_start_from_imu_only_computes_what_it_computed(kind, clip):
    """model.warm_start: a model started from an IMU-only network gives its outputs exactly
    (the distance columns are zero, the GCN's correction zero), whatever the distances,
    and then learns from them: the new columns get gradients."""
    source = tiny_model("imu_only").double()
    with torch.no_grad():  # a source unlike a fresh init, so a missed copy shows
        for p in source.parameters():
            p.add_(0.05 * torch.randn_like(p))
    model = tiny_model(kind, gcn_prior=True).double()
    done = warm_start(model, source.state_dict())
    assert set(done["widened"]) == {"uip": {"decoder.inp.weight"}, "no_gcn": {"pos_lstm.inp.weight", "decoder.inp.weight"},
                                    "imu_only": set()}[kind]
    assert (len(done["new"]) > 0) == (kind == "uip")  # the GCN
    x = as_input(clip, 40).double()
    source.eval(), model.eval()
    with torch.no_grad():
        ref, _ = source(x)
        x2 = x.clone()
        x2[..., DIST] = x2[..., DIST] * 1.3  # other distances: still the same output
        for inp in (x, x2):
            out, _ = model(inp)
            for key in ("p_fused", "rot_local", "contact_prob", "root_pos"):
                assert torch.allclose(out[key], ref[key], atol=1e-12), key
    if kind != "imu_only":
        model.train()
        out, _ = model(x)
        (out["rot_local"].sum() + out["p_fused"].sum()).backward()
        n_source = source.decoder.inp.weight.shape[1]  # the distances come after these
        assert model.decoder.inp.weight.grad[:, n_source:].abs().max() > 0


def test_warm_start_refuses_an_incompatible_source():
    source = tiny_model("imu_only").state_dict()
    model = UIPModel(ModelConfig(kind="imu_only", hidden=8, layers=1))
    with pytest.raises(ValueError, match="warm start"):
        warm_start(model, source)


def test_distance_pull_points_where_the_measurements_disagree():
    """Measured = estimated: no pull. One pair measured longer: its two nodes pushed apart
    along their line by the difference, nobody else moved, pulls summing to zero. A missing
    distance pulls nowhere."""
    torch.manual_seed(3)
    pts = torch.randn(1, 1, 6, 3)
    pts[..., 5, :] = 0.0
    exact = pairwise_distances(pts[..., :5, :])
    assert distance_pull(pts, exact).abs().max() < 1e-6
    k = 3
    i, j = PAIRS[k]
    longer = exact.clone()
    longer[..., k] += 0.2
    pull = distance_pull(pts, longer)[0, 0]
    u = (pts[0, 0, i] - pts[0, 0, j]) / (pts[0, 0, i] - pts[0, 0, j]).norm()
    assert torch.allclose(pull[i], 0.2 * u, atol=1e-5) and torch.allclose(pull[j], -0.2 * u, atol=1e-5)
    assert torch.allclose(pull.sum(0), torch.zeros(3), atol=1e-6)
    assert pull[[m for m in range(6) if m not in (i, j)]].abs().max() < 1e-6
    longer[..., k] = float("nan")
    assert distance_pull(pts, longer).abs().max() < 1e-6


def test_effective_args_fill_new_fields_and_drop_what_the_kind_does_not_use():
    """Resuming compares these: a checkpoint written before a field existed, or a baseline
    run whose config also set GCN options, still resumes; a real change does not."""
    from dataclasses import asdict
    from train.model import effective_args
    old = {k: v for k, v in asdict(ModelConfig(kind="imu_only")).items() if k not in ("corr_smoothing", "decoder_distances")}
    assert effective_args(old) == effective_args(asdict(ModelConfig(kind="imu_only", gcn_prior=True, corr_smoothing=0.8)))
    assert effective_args(old) != effective_args(asdict(ModelConfig(kind="imu_only", hidden=128)))
    uip = asdict(ModelConfig(kind="uip", gcn_prior=True))
    assert effective_args(uip) == effective_args({**uip, "corr_window": 10})  # no smoothing: its window is moot
    assert effective_args(uip) != effective_args({**uip, "corr_smoothing": 0.8})
    assert effective_args(uip) != effective_args({**uip, "decoder_distances": False})
    assert effective_args(uip) == effective_args({**uip, "pose_smoothing": 0.3})  # chosen after training


def test_perturbed_truth_mixes_noisy_truth_and_the_estimate():
    torch.manual_seed(0)
    target, estimate = torch.zeros(400, 30, 5, 3), torch.full((400, 30, 5, 3), 7.0)
    mixed = perturbed_truth(target, estimate, 0.5, 0.15)
    from_truth = (mixed.abs() < 1.0).all(-1).all(-1).all(-1)  # (B,): whole windows come from one side
    assert 0.4 < from_truth.float().mean() < 0.6
    assert torch.equal(mixed[~from_truth], estimate[~from_truth])
    noise = mixed[from_truth]
    assert 0.03 < noise.std() < 0.12 and noise.abs().max() < 1.0  # up to 0.15 per window, drawn uniformly
    assert torch.equal(perturbed_truth(target, estimate, 0.0, 0.15), estimate)


def test_analytic_limbs_recover_thighs_and_upper_arms_from_true_positions():
    """A pose whose knees bend about x and elbows about y (the hinges AnalyticLimbs
    assumes), with random hips, spine, collars and shoulders: from the true node positions
    and orientations the closed form gives back every hip, knee, shoulder and elbow, whatever
    the decoder said about them; at weight 0.5 it lands between the two (a 6D blend, so not
    on the geodesic)."""
    from train.body.skeleton import forward_kinematics, load_body, sensor_mounts, tpose_normaliser_m
    from train.layout import SENSOR_JOINTS
    from train.model import AnalyticLimbs
    rng = np.random.default_rng(3)
    body = load_body()
    t = 40
    local = axis_angle_to_rotmat(rng.normal(scale=0.6, size=(t, 24, 3)))
    local[:, 0] = np.eye(3)  # root frame
    for knee in (4, 5):
        local[:, knee] = axis_angle_to_rotmat(np.stack([rng.uniform(0, 2.0, t), np.zeros(t), np.zeros(t)], -1))
    for elbow, sign in ((18, 1.0), (19, -1.0)):
        local[:, elbow] = axis_angle_to_rotmat(np.stack([np.zeros(t), sign * rng.uniform(0, 2.0, t), np.zeros(t)], -1))
    rot_g, pos = forward_kinematics(local, body)
    mounts = sensor_mounts(rot_g, pos, body)  # (T, 6, 3), root frame
    n = tpose_normaliser_m(body)
    leaf = torch.tensor((mounts[:, :5] - mounts[:, 5:]) / n, dtype=torch.float32)[None]
    ori = torch.tensor(rot_g[:, list(SENSOR_JOINTS)], dtype=torch.float32)[None]  # leaves root-relative: root is identity
    decoder = local.copy()
    for j in (1, 2, 4, 5, 16, 17, 18, 19):
        decoder[:, j] = axis_angle_to_rotmat(rng.normal(scale=0.8, size=(t, 3)))
    dec = torch.tensor(decoder, dtype=torch.float32)[None]
    out = AnalyticLimbs(ModelConfig(limb_ik=1.0), body.offsets_m, body.mount_m, n)(dec, leaf, ori)[0].double().numpy()
    angle = lambda a, b: np.degrees(np.arccos(np.clip((np.einsum("...ij,...ij->...", a, b) - 1) / 2, -1, 1)))  # noqa: E731
    for j in (1, 2, 4, 5, 16, 17, 18, 19):
        assert angle(out[:, j], local[:, j]).max() < 0.05, j
    half = AnalyticLimbs(ModelConfig(limb_ik=0.5), body.offsets_m, body.mount_m, n)(dec, leaf, ori)[0].double().numpy()
    to_truth, to_decoder = angle(half[:, 1], local[:, 1]), angle(half[:, 1], decoder[:, 1])
    assert (to_truth > 0.1).all() and (to_decoder > 0.1).all()
    apart = angle(local[:, 1], decoder[:, 1])
    assert (to_truth < apart).all() and (to_decoder < apart).all()


def test_analytic_limbs_swing_the_spine_towards_the_head_node():
    """The decoder's spine bent wrong: AnalyticLimbs turns spine1-3 so that the spine1 ->
    head joint direction comes close to the one the head node's true position gives, keeps
    the spine's twist about it, and leaves a spine that already points there as it is."""
    from train.body.skeleton import forward_kinematics, load_body, sensor_mounts, tpose_normaliser_m
    from train.layout import SENSOR_JOINTS
    from train.model import AnalyticLimbs
    rng = np.random.default_rng(5)
    body = load_body()
    t = 30
    local = axis_angle_to_rotmat(rng.normal(scale=0.3, size=(t, 24, 3)))
    local[:, 0] = np.eye(3)
    rot_g, pos = forward_kinematics(local, body)
    mounts = sensor_mounts(rot_g, pos, body)
    n = tpose_normaliser_m(body)
    leaf = torch.tensor((mounts[:, :5] - mounts[:, 5:]) / n, dtype=torch.float64)[None]
    ori = torch.tensor(rot_g[:, list(SENSOR_JOINTS)], dtype=torch.float64)[None]
    limbs = AnalyticLimbs(ModelConfig(limb_ik=1.0), body.offsets_m, body.mount_m, n).double()
    direction = lambda l: (lambda p: (p[:, 15] - p[:, 3]) / np.linalg.norm(p[:, 15] - p[:, 3], axis=-1, keepdims=True))(  # noqa: E731
        forward_kinematics(l, body)[1])
    truth = direction(local)
    same = limbs(torch.tensor(local)[None], leaf, ori)[0].numpy()
    assert np.abs(same[:, [3, 6, 9]] - local[:, [3, 6, 9]]).max() < 1e-6
    bent = local.copy()
    for j in (3, 6, 9):
        bent[:, j] = axis_angle_to_rotmat(rng.normal(scale=0.25, size=(t, 3))) @ local[:, j]
    out = limbs(torch.tensor(bent)[None], leaf, ori)[0].numpy()
    before = np.degrees(np.arccos(np.clip((direction(bent) * truth).sum(-1), -1, 1)))
    after = np.degrees(np.arccos(np.clip((direction(out) * truth).sum(-1), -1, 1)))
    assert before.mean() > 10 and after.mean() < 0.4 * before.mean(), (before.mean(), after.mean())  # a third at each of three places: most of the way
    assert np.allclose(out[:, [12, 13, 14, 15]], bent[:, [12, 13, 14, 15]])  # neck, collars and head: the decoder's
