import numpy as np
import pytest
import torch

from cvgraph.descriptors.loss import soft_margin_triplet
from cvgraph.descriptors.model import PRESETS, CVMNet
from cvgraph.descriptors.netvlad import NetVLAD


def test_netvlad_matches_a_hand_computation():
    torch.manual_seed(0)
    layer = NetVLAD(dim=3, clusters=2)
    x = torch.randn(1, 3, 2, 2)
    got = layer(x).detach().numpy()[0]

    w = layer.assign.weight.detach().numpy()[:, :, 0, 0]
    b = layer.assign.bias.detach().numpy()
    c = layer.centroids.detach().numpy()
    feats = x.numpy()[0].reshape(3, -1).T  # (N, C)
    feats = feats / np.linalg.norm(feats, axis=1, keepdims=True)
    logits = feats @ w.T + b
    soft = np.exp(logits) / np.exp(logits).sum(1, keepdims=True)  # (N, K)
    vlad = np.stack([(soft[:, k : k + 1] * (feats - c[k])).sum(0) for k in range(2)])
    vlad /= np.linalg.norm(vlad, axis=1, keepdims=True)
    vlad = vlad.ravel() / np.linalg.norm(vlad.ravel())
    np.testing.assert_allclose(got, vlad, rtol=1e-5, atol=1e-6)


def test_netvlad_shape_and_normalisation():
    layer = NetVLAD(dim=16, clusters=8)
    out = layer(torch.randn(5, 16, 4, 7)).detach()
    assert out.shape == (5, 8 * 16)
    np.testing.assert_allclose(out.norm(dim=1).numpy(), 1.0, rtol=1e-5)
    blocks = out.reshape(5, 8, 16).norm(dim=2).numpy()
    np.testing.assert_allclose(blocks, 1 / np.sqrt(8), rtol=1e-4)  # intra-normalised


def test_kmeans_init_assigns_each_feature_to_its_nearest_centroid():
    rng = np.random.default_rng(0)
    centres = np.eye(4, 6) * 5
    feats = np.vstack([c + rng.normal(0, 0.05, (50, 6)) for c in centres])
    layer = NetVLAD(dim=6, clusters=4)
    layer.init_centroids(feats)
    x = torch.from_numpy(feats.T.reshape(1, 6, 200, 1).astype(np.float32))
    soft = torch.softmax(layer.assign(torch.nn.functional.normalize(x, dim=1)), 1)
    best = soft[0, :, :, 0].argmax(0).numpy()
    for i in range(4):
        assert len(set(best[i * 50 : (i + 1) * 50])) == 1


def test_loss_matches_a_hand_computation():
    g = torch.nn.functional.normalize(
        torch.tensor([[1.0, 0.0], [0.6, 0.8], [0.0, 1.0]])
    )
    a = torch.nn.functional.normalize(
        torch.tensor([[0.9, 0.1], [0.5, 0.9], [0.2, 1.0]])
    )
    same = torch.zeros(3, 3, dtype=torch.bool)
    same[0, 1] = same[1, 0] = True  # 0 and 1 are the same place: not negatives
    got = float(soft_margin_triplet(g, a, alpha=10.0, same_place=same))
    d = 2 - 2 * (g @ a.T).numpy()
    terms = []
    for i in range(3):
        for j in range(3):
            if i != j and not same[i, j]:
                terms.append(np.log1p(np.exp(10 * (d[i, i] - d[i, j]))))  # ground i
                terms.append(np.log1p(np.exp(10 * (d[j, j] - d[i, j]))))  # aerial j
    assert got == pytest.approx(np.mean(terms), rel=1e-5)
    hard = float(soft_margin_triplet(g, a, 10.0, same, hard_fraction=0.5))
    assert hard == pytest.approx(np.mean(sorted(terms)[-4:]), rel=1e-5)


def test_cpu_preset_embeds_to_unit_descriptors():
    model = CVMNet(PRESETS["cpu"]).eval()
    g, a = model(torch.randn(2, 3, 32, 64), torch.randn(2, 3, 64, 64))
    assert g.shape == a.shape == (2, 256)
    np.testing.assert_allclose(g.norm(dim=1).detach().numpy(), 1.0, rtol=1e-5)


def test_the_papers_full_configuration_builds_and_runs():
    model = CVMNet(PRESETS["paper"]).eval()
    vgg_convs = [m for m in model.ground.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(vgg_convs) == 13 and vgg_convs[-1].out_channels == 512
    assert model.fc.in_features == 64 * 512 and model.fc.out_features == 4096
    with torch.no_grad():
        g, a = model(torch.randn(1, 3, 64, 128), torch.randn(1, 3, 64, 64))
    assert g.shape == a.shape == (1, 4096)
