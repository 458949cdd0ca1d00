"""The engine's loss and hand-written gradient against the same network in PyTorch (autograd)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from assocvae._core import vae as core  # noqa: E402


def torch_loss(params, shapes, xv, xm, ev, em, d, w_v, w_m, lam, assoc, lim):
    """Loss of the associative VAE written directly with torch ops."""

    def mlp(prefix, h):
        n = sum(1 for k in shapes if k.startswith(prefix) and k.endswith(".weight"))
        for i in range(n):
            h = h @ params[f"{prefix}.{i}.weight"] + params[f"{prefix}.{i}.bias"]
            if i + 1 < n:
                h = torch.relu(h)
        return h

    b = xv.shape[0]
    ov, om = mlp("image_encoder", xv), mlp("motion_encoder", xm)
    mv, lvv, mm, lvm = ov[:, :d], ov[:, d:], om[:, :d], om[:, d:]
    if lim > 0:
        lvv, lvm = lim * torch.tanh(lvv / lim), lim * torch.tanh(lvm / lim)
    zv, zm = mv + torch.exp(0.5 * lvv) * ev, mm + torch.exp(0.5 * lvm) * em
    rv = torch.nn.functional.binary_cross_entropy_with_logits(mlp("image_decoder", zv), xv, reduction="sum") / b
    rm = 0.5 * ((mlp("motion_decoder", zm) - xm) ** 2).sum() / b
    kv = 0.5 * (torch.exp(lvv) + mv**2 - 1 - lvv).sum() / b
    km = 0.5 * (torch.exp(lvm) + mm**2 - 1 - lvm).sum() / b

    def kl(m1, l1, m2, l2):
        return 0.5 * (l2 - l1 + (torch.exp(l1) + (m1 - m2) ** 2) * torch.exp(-l2) - 1).sum() / b

    a = kl(mv, lvv, mm, lvm) + (kl(mm, lvm, mv, lvv) if assoc == "symmetric" else 0)
    return w_v * (rv + kv) + w_m * (rm + km) + lam * a, (rv, kv, rm, km, a)


@pytest.mark.parametrize("assoc,lim", [("symmetric", 10.0), ("forward", 10.0), ("symmetric", 0.5), ("symmetric", 0.0)])
def test_loss_and_gradient_match_torch(assoc, lim):
    d = 3
    m = core.Model(
        image_dim=30, motion_dim=8, latent_dim=d, image_hidden=[20, 12], motion_hidden=[10], seed=2, logvar_limit=lim
    )
    trainer = core.Trainer(
        m, core.TrainOptions(w_v=5.0, w_m=1.5, assoc_weight=2.0, assoc=assoc, batch_size=16, threads=2)
    )
    rng = np.random.default_rng(0)
    xv = rng.uniform(0, 1, (16, 30)).astype(np.float32)
    xm = rng.normal(size=(16, 8)).astype(np.float32)
    ev = rng.normal(size=(16, d)).astype(np.float32)
    em = rng.normal(size=(16, d)).astype(np.float32)
    losses, grad = trainer.loss_and_grad(xv, xm, ev, em)

    shapes = m.param_shapes()
    params = {k: torch.tensor(v, dtype=torch.float64, requires_grad=True) for k, v in m.get_params().items()}
    t = {k: torch.tensor(v, dtype=torch.float64) for k, v in dict(xv=xv, xm=xm, ev=ev, em=em).items()}
    total, terms = torch_loss(params, shapes, t["xv"], t["xm"], t["ev"], t["em"], d, 5.0, 1.5, 2.0, assoc, lim)
    total.backward()
    np.testing.assert_allclose(losses["total"], total.item(), rtol=2e-5)
    for name, ref in zip(["recon_image", "kl_image", "recon_motion", "kl_motion", "assoc"], terms):
        np.testing.assert_allclose(losses[name], ref.item(), rtol=2e-5, atol=1e-6)
    ref_grad = np.concatenate([params[k].grad.numpy().ravel() for k in shapes])
    scale = np.abs(ref_grad).max()
    np.testing.assert_allclose(grad, ref_grad, atol=2e-5 * scale)
