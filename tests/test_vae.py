"""assocvae.vae: the associative VAE's Python API on small networks."""

import threading

import numpy as np
import pytest
from assocvae._io import FileFormatError
from assocvae.vae import AssociativeVAE, TrainingDiverged

SMALL = dict(image_dim=36, motion_dim=10, latent_dim=2, image_hidden=(24, 16), motion_hidden=(16,))


def pairs(n=256, seed=0):
    """Images: a blob on a 6x6 grid placed by (u, v); motions: a smooth map of (u, v)."""
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    g = np.linspace(-1, 1, 6)
    px, py = np.meshgrid(g, g)
    img = np.exp(-((px[None] - u[:, None, None]) ** 2 + (py[None] - v[:, None, None]) ** 2) / 0.3)
    k = np.arange(10)
    mot = 3.0 * np.sin(np.outer(u, k + 1) * 0.7) + 2.0 * np.outer(v, np.cos(k)) + 5.0
    return img.reshape(n, 36), mot


def model(**kw):
    cfg = dict(SMALL, threads=1, seed=3)
    cfg.update(kw)
    return AssociativeVAE(**cfg)


def test_shapes_and_ranges():
    m = model()
    x, y = pairs(20)
    mu, lv = m.encode(x, "image")
    assert mu.shape == lv.shape == (20, 2) and mu.dtype == np.float32
    p = m.decode(mu, "image")
    assert p.shape == (20, 36) and np.all((p > 0) & (p < 1))
    assert m.decode(mu, "motion").shape == (20, 10)
    assert m.image_to_motion(x).shape == (20, 10)
    assert m.motion_to_image(y).shape == (20, 36)
    assert m.reconstruct(x, "image").shape == (20, 36)
    img, mot = m.sample(7, seed=1)
    assert img.shape == (7, 36) and mot.shape == (7, 10)
    e = m.elbo(x, "image", n_samples=2)
    assert e.shape == (20,) and np.all(e < 0)
    assert "AssociativeVAE" in repr(m)


def test_fit_learns_association_and_standardises():
    x, y = pairs(1024, 1)
    xt, yt = pairs(128, 2)
    m = model(w_v=1.0, assoc_weight=1.0)
    m.fit(None, y, epochs=1, progress=False)  # sets the motion statistics
    before = m.evaluate(x, y)["total"]
    h = m.fit(x, y, validation=(xt, yt), epochs=30, batch_size=32, progress=False)
    assert set(h["train"]) == {"total", "recon_image", "kl_image", "recon_motion", "kl_motion", "assoc"}
    assert len(h["train"]["total"]) == 30 and len(h["validation"]["assoc"]) == 30
    assert h["train"]["total"][-1] < 0.6 * before
    np.testing.assert_allclose(m.motion_mean, y.mean(axis=0))
    pred = m.image_to_motion(xt)
    err = np.linalg.norm(pred - yt, axis=1).mean()
    base = np.linalg.norm(yt - y.mean(axis=0), axis=1).mean()
    assert err < 0.8 * base  # original units, clearly better than the mean motion
    pred_s = m.image_to_motion(xt, n_samples=8, seed=1)
    assert pred_s.shape == pred.shape
    np.testing.assert_array_equal(pred_s, m.image_to_motion(xt, n_samples=8, seed=1))


def test_association_off_leaves_latents_unaligned():
    x, y = pairs(1024, 1)
    on, off = model(w_v=1.0, assoc_weight=1.0), model(w_v=1.0, assoc_weight=0.0)
    for m in (on, off):
        m.fit(x, y, epochs=30, batch_size=32, progress=False)
    xt, yt = pairs(64, 5)
    err = {}
    for name, m in (("on", on), ("off", off)):
        err[name] = np.linalg.norm(m.image_to_motion(xt) - yt, axis=1).mean()
    assert err["on"] < 0.8 * err["off"]


def test_deterministic_for_seed_and_threads():
    x, y = pairs(200, 3)
    a, b, c = model(threads=1), model(threads=1), model(threads=2)
    for m in (a, b, c):
        m.fit(x, y, epochs=3, batch_size=16, seed=7, progress=False)
    pa, pb, pc = (m.core.get_params() for m in (a, b, c))
    for k in pa:
        np.testing.assert_array_equal(pa[k], pb[k])
        np.testing.assert_array_equal(pa[k], pc[k])
    d = model(threads=1)
    d.fit(x, y, epochs=3, batch_size=16, seed=8, progress=False)
    assert any(not np.array_equal(pa[k], d.core.get_params()[k]) for k in pa)


@pytest.mark.parametrize("which", ["image", "motion"])
def test_single_modality_training(which):
    x, y = pairs(128, 4)
    m = model()
    before = m.core.get_params()
    h = m.fit(x if which == "image" else None, y if which == "motion" else None, epochs=5, progress=False)
    after = m.core.get_params()
    other = "motion" if which == "image" else "image"
    for k in before:
        same = np.array_equal(before[k], after[k])
        assert same == k.startswith(other), k
    assert h["train"]["assoc"] == [0.0] * 5
    assert (m.motion_mean is not None) == (which == "motion")


def test_early_stopping_restores_best():
    x, y = pairs(128, 6)
    xt, yt = pairs(32, 7)
    m = model(lr=3e-3)
    h = m.fit(x, y, validation=(xt, yt), epochs=25, early_stopping=2, batch_size=32, progress=False)
    best = h["best_epoch"]
    assert h["validation"]["total"][best - 1] == min(h["validation"]["total"])
    # the restored weights reproduce the best epoch's validation loss (same seeded draws)
    np.testing.assert_allclose(m.evaluate(xt, yt, seed=12345)["total"], h["validation"]["total"][best - 1], rtol=1e-6)


def test_save_load_round_trip_and_refusals(tmp_path):
    x, y = pairs(64, 8)
    m = model()
    m.fit(x, y, epochs=2, progress=False)
    p = tmp_path / "m.npz"
    m.save(p)
    m2 = AssociativeVAE.load(p)
    assert m2.config == m.config
    np.testing.assert_array_equal(m2.image_to_motion(x), m.image_to_motion(x))
    np.testing.assert_array_equal(m2.motion_std, m.motion_std)
    raw = p.read_bytes()
    (tmp_path / "t.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(FileFormatError):
        AssociativeVAE.load(tmp_path / "t.npz")
    # a file whose arrays do not fit its configuration
    from assocvae._io import load_bundle, save_bundle

    arrays, header = load_bundle(p, kind="assocvae.vae", versions=(1,))
    header["meta"]["config"]["latent_dim"] = 3
    save_bundle(tmp_path / "bad.npz", arrays, kind="assocvae.vae", version=1, meta=header["meta"])
    with pytest.raises(FileFormatError, match="do not match|shape"):
        AssociativeVAE.load(tmp_path / "bad.npz")
    save_bundle(tmp_path / "other.npz", arrays, kind="something.else", version=1, meta=header["meta"])
    with pytest.raises(FileFormatError):
        AssociativeVAE.load(tmp_path / "other.npz")
    with pytest.raises(FileNotFoundError):
        AssociativeVAE.load(tmp_path / "missing.npz")
    assert not list(tmp_path.glob("*.tmp"))


def test_bad_input_is_refused():
    m = model()
    x, y = pairs(10)
    with pytest.raises(ValueError, match="shape"):
        m.encode(np.zeros((3, 35)), "image")
    with pytest.raises(ValueError, match="NaN"):
        bad = x.copy()
        bad[0, 0] = np.nan
        m.encode(bad, "image")
    with pytest.raises(ValueError, match="NaN|Inf"):
        bady = y.copy()
        bady[1, 1] = np.inf
        m.fit(None, bady, epochs=1, progress=False)
    with pytest.raises(ValueError, match="<= 1"):
        m.fit(x * 3, y, epochs=1, progress=False)
    with pytest.raises(ValueError, match="empty"):
        m.fit(np.zeros((0, 36)), np.zeros((0, 10)), epochs=1, progress=False)
    with pytest.raises(ValueError, match="same number of rows"):
        m.fit(x, y[:5], epochs=1, progress=False)
    with pytest.raises(ValueError, match="both None"):
        m.fit(None, None)
    with pytest.raises(ValueError, match="modality"):
        m.encode(x, "sound")
    with pytest.raises(ValueError, match="assoc"):
        AssociativeVAE(assoc="both")
    with pytest.raises(TypeError):
        AssociativeVAE(latent_dim=2.5)
    with pytest.raises(ValueError):
        m.fit(x, y, epochs=0)
    with pytest.raises(ValueError, match="shape"):
        m.decode(np.zeros((2, 3)), "image")
    with pytest.raises(ValueError, match="same modalities"):
        m.fit(x, y, validation=(x, None), epochs=1, progress=False)


def test_latent_mean_path_is_encode_then_decode():
    # image_to_motion / reconstruct(image) without draws run encode and decode in one
    # engine call that also reads the images' extremes and restores motion units:
    # the bits of the separate calls, and the refusals of the checked path.
    m = model()
    x, y = pairs(40)
    m.fit(x, y, epochs=2, progress=False)
    mu, _ = m.encode(x, "image")
    assert np.array_equal(m.image_to_motion(x), m.decode(mu, "motion"))
    assert m.image_to_motion(x).dtype == np.float64
    assert np.array_equal(m.reconstruct(x, "image"), m.decode(mu, "image"))
    assert np.array_equal(m.image_to_motion(x[3:4]), m.image_to_motion(x)[3:4])
    assert np.array_equal(m.image_to_motion(x.tolist()), m.image_to_motion(x))  # lists, float64
    raw = model()  # no motion statistics yet: standardised units are the units
    assert np.array_equal(raw.image_to_motion(x), raw.decode(raw.encode(x, "image")[0], "motion"))
    for bad, match in [(np.nan, "NaN"), (np.inf, "NaN or Inf"), (1.5, "<= 1"), (-0.5, ">= 0")]:
        b = x.copy()
        b[7, 5] = bad
        with pytest.raises(ValueError, match=match):
            m.image_to_motion(b)
    with pytest.raises(ValueError, match=r"images: expected shape"):
        m.image_to_motion(np.zeros((2, 35)))
    with pytest.raises(ValueError, match="empty"):
        m.image_to_motion(np.zeros((0, 36)))


def test_divergence_names_epoch_and_term():
    x, y = pairs(64, 9)
    m = model(lr=1e12)  # one Adam step moves every weight by ~1e12: the next forward overflows
    with pytest.raises(TrainingDiverged, match=r"epoch 1 \(step 2\).*'recon_image'") as info:
        m.fit(x, y, epochs=3, batch_size=32, progress=False)
    assert info.value.epoch == 1 and info.value.term == "recon_image"
    for v in m.core.get_params().values():  # kept at the last finite step
        assert np.all(np.isfinite(v))
    with pytest.raises(ValueError, match="overflow"):
        model().fit(x, y, motion_mean=np.zeros(10), motion_std=np.full(10, 1e-38), progress=False)


def test_inference_is_thread_safe_and_fit_is_exclusive():
    x, y = pairs(300, 10)
    m = model(threads=2)
    m.fit(x, y, epochs=2, progress=False)
    ref = m.image_to_motion(x)
    ref_e = m.elbo(x, "image", n_samples=2, seed=4)
    out = [None] * 6
    errs = []

    def work(i):
        try:
            out[i] = (m.image_to_motion(x), m.elbo(x, "image", n_samples=2, seed=4))
        except Exception as e:  # pragma: no cover - reported below
            errs.append(e)

    ts = [threading.Thread(target=work, args=(i,)) for i in range(6)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errs
    for o in out:
        np.testing.assert_array_equal(o[0], ref)
        np.testing.assert_array_equal(o[1], ref_e)

    big_x, big_y = pairs(4000, 11)
    started = threading.Event()
    result = {}

    def long_fit():
        started.set()
        try:
            result["h"] = m.fit(big_x, big_y, epochs=30, progress=False)
        except Exception as e:  # pragma: no cover
            result["e"] = e

    t = threading.Thread(target=long_fit)
    t.start()
    started.wait()
    import time

    deadline = time.time() + 10
    while not m.lock.training_now and time.time() < deadline:
        time.sleep(0.001)
    with pytest.raises(RuntimeError, match="already running"):
        m.fit(x, y, epochs=1, progress=False)
    with pytest.raises(RuntimeError, match="being trained"):
        m.encode(x, "image")
    with pytest.raises(RuntimeError, match="being trained"), m.lock.reading():  # the public lock says the same
        pass
    t.join()
    assert "h" in result and not m.lock.training_now and m.lock.readers == 0


def test_progress_bar_runs(capsys):
    x, y = pairs(64, 12)
    m = model()
    m.fit(x, y, epochs=2, progress=True)
    assert "epoch" in capsys.readouterr().err


def test_elbo_motion_units():
    x, y = pairs(50, 13)
    m = model()
    m.fit(None, y, epochs=1, progress=False)
    e = m.elbo(y, "motion", n_samples=3, seed=2)
    e_std = m.core.elbo("motion", ((y - m.motion_mean) / m.motion_std).astype(np.float32), 3, 2, 1)
    np.testing.assert_allclose(e, e_std - np.log(m.motion_std).sum(), rtol=1e-6)


def test_cli_train(tmp_path):
    from assocvae.cli import main

    x, y = pairs(120, 14)
    p = tmp_path / "pairs.npz"
    np.savez(p, images=x, xm=y)
    out = tmp_path / "model.npz"
    rc = main(
        [
            "train",
            str(p),
            "--out",
            str(out),
            "--epochs",
            "3",
            "--latent-dim",
            "2",
            "--no-progress",
            "--history",
            str(tmp_path / "h.json"),
            "--threads",
            "1",
        ]
    )
    assert rc == 0 and out.exists()
    m = AssociativeVAE.load(out)
    assert m.config["image_dim"] == 36 and m.config["motion_dim"] == 10
    assert m.image_to_motion(x[:3]).shape == (3, 10)
    np.savez(tmp_path / "empty.npz", other=np.zeros(3))
    assert main(["train", str(tmp_path / "empty.npz"), "--out", str(out)]) == 1
