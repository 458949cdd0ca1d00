"""The main job end to end (``assocvae run --quick``) and motion from any image (``assocvae infer``)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from assocvae import data
from assocvae.cli import main
from assocvae.pipeline import RunConfig, image_to_motion, load_skill


def test_run_quick_writes_the_report(quick_report):
    out = quick_report
    report = (out / "report.md").read_text()
    for name in (
        "associative VAE",
        "associative VAE, ink-matched",
        "associative VAE, ink traced (default)",
        "ink traced, no learning",
        "VAE without association",
        "GMM full",
        "GMM diag",
        "GMM full+pca",
        "GMM diag+pca",
        "nearest neighbour (pixels)",
        "class mean (oracle: true label given)",
    ):
        assert f"| {name}" in report
    assert "Letter reader (coherence judge" in report and "DTW [mm]" in report
    assert "| associative VAE | 0." in report.split("## Reconstruction")[1]
    results = json.loads((out / "results.json").read_text())
    for v in results["reconstruction"].values():
        assert 0 < v["image_mae"] < 1 and v["motion_basis_error"] > 0
    scores = results["scores"][0]
    assert len(scores) == 11
    for s in scores:
        assert np.isfinite(s["basis_error"]) and s["basis_error"] > 0
        assert np.isfinite(s["cartesian_mm"]) and s["cartesian_mm"] > 0
        assert 0 < s["shape_mm"] <= s["cartesian_mm"] + 1e-9  # nearest points are never farther
        assert 0 <= s["image_iou"] <= 1 and 0 <= s["coherence"] <= 1 and s["size_ratio"] > 0
    assert [s["oracle"] for s in scores] == [False] * 10 + [True]
    assert all(np.isfinite(s["dtw_mm"]) and s["dtw_mm"] > 0 for s in scores)
    judge = results["classifier"]["0"]
    assert 0 < judge["accuracy_test_images"] <= 1 and judge["iou_ilqr_paths"] > 0.5
    assert "shape_mm" in results["cem"]
    # occluded images: the visible ink followed, the rest from the model
    assert "| CEM completion, ink traced |" in report
    cem_shape = results["cem"]["shape_mm"]
    assert np.isfinite(cem_shape["CEM completion, ink traced"])
    for fig in ("fig4_motion_from_images", "fig5_model_comparison", "fig6_occluded_images", "latent_codes"):
        assert (out / "figures" / f"{fig}.png").read_bytes()[:4] == b"\x89PNG"
    for model in ("vae", "vae_no_assoc", "gmm_full", "gmm_diag", "gmm_full_pca", "gmm_diag_pca"):
        assert (out / "models" / f"{model}.npz").stat().st_size > 1000
    # checkpoints for resuming: both networks and every GMM candidate
    assert (out / "checkpoints" / "vae_seed0.npz").is_file()
    assert len(list((out / "checkpoints" / "gmm").glob("*.npz"))) == 8
    # every model's per-sample metrics (the spread Figure 5 draws), one value per test sample
    with np.load(out / "per_sample.npz") as ps:
        names = {k.split("/")[0] for k in ps.files}
        assert names == {s["name"] for s in scores}
        n_test = scores[0]["n_test"]
        assert all(ps[f"{n}/basis_error"].shape == (n_test,) for n in names)
        vae_row = next(s for s in scores if s["name"] == "associative VAE")
        np.testing.assert_allclose(ps["associative VAE/basis_error"].mean(), vae_row["basis_error"], rtol=1e-6)
    assert "whiskers" in report and "per_sample.npz" in report
    hs = data.HandwritingSet.load(out / "handwriting.npz")
    assert len(hs) == 80
    # the test samples come from writers not seen in training
    from assocvae.data import writer_split_indices
    from assocvae.motions_gen import MotionPairs

    pairs = MotionPairs.load(out / "pairs.npz")
    tr, va, te = writer_split_indices(pairs.writers, (0.8, 0.1, 0.1), seed=0)
    assert not set(pairs.writers[tr]) & set(pairs.writers[te])
    assert results["stage_seconds"]["handwriting data"] > 0


def _photo_of(stroke, angle=4.0, size=240):
    a = np.deg2rad(angle)
    s = stroke @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    img = np.full((size, size), 0.7, np.float32)
    pts = (s * np.array([1, -1]) / 3.0 * 0.6 * size + size / 2).astype(np.int32)
    cv2.polylines(img, [pts], False, 0.15, 7, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), 1.2)
    img += np.random.default_rng(0).normal(0, 0.02, img.shape).astype(np.float32)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def test_infer_on_rendered_and_photographed_letters(quick_report, tmp_path):
    model_path = quick_report / "models" / "vae.npz"
    hs = data.HandwritingSet.load(quick_report / "handwriting.npz")
    stroke = hs.strokes[0]
    clean = tmp_path / "clean.png"
    cv2.imwrite(str(clean), ((1 - hs.images[0].reshape(28, 28)) * 255).astype(np.uint8))
    photo = tmp_path / "photo.jpg"
    cv2.imwrite(str(photo), _photo_of(stroke))
    out = tmp_path / "motions"
    assert main(["infer", str(clean), str(photo), "--model", str(model_path), "--out", str(out)]) == 0
    for name in ("clean", "photo"):
        q = np.load(out / f"{name}_joints.npy")
        assert q.shape == (100, 7) and np.all(np.isfinite(q))
        csv = np.loadtxt(out / f"{name}_joints.csv", delimiter=",", skiprows=1)
        np.testing.assert_allclose(csv[:, 1:], q, rtol=1e-6, atol=1e-9)
        path = np.loadtxt(out / f"{name}_path.csv", delimiter=",", skiprows=1)
        assert path.shape == (100, 3)
        # the pen stays near the writing plane, around the letter's centre
        assert np.all(np.abs(path.mean(axis=0) - [0.844, -0.357, 0.257]) < 0.05)
        assert (out / f"{name}_motion.png").exists()
    # the photographed letter leads to nearly the motion of the clean image with eq. (6) (ink
    # matching, the default, searches from there and may end at another motion for each)
    eq6 = tmp_path / "eq6"
    assert (
        main(["infer", str(clean), str(photo), "--model", str(model_path), "--out", str(eq6), "--ink-match", "0"]) == 0
    )
    p_clean = np.loadtxt(eq6 / "clean_path.csv", delimiter=",", skiprows=1)
    p_photo = np.loadtxt(eq6 / "photo_path.csv", delimiter=",", skiprows=1)
    assert np.linalg.norm(p_clean - p_photo, axis=1).mean() < 0.02
    # an unreadable file is a clear error, not a crash
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG broken")
    assert main(["infer", str(bad), "--model", str(model_path), "--out", str(out)]) == 1


def test_image_to_motion_api_and_occlusion(quick_report):
    model, features, arm = load_skill(quick_report / "models" / "vae.npz")
    hs = data.HandwritingSet.load(quick_report / "handwriting.npz")
    x = hs.images[:3]
    res = image_to_motion(x, model, features=features, arm=arm, ink_match=0)  # eq. (6)
    assert res.xm.shape == (3, 147) and res.q.shape == (3, 100, 7) and res.path.shape == (3, 100, 3)
    np.testing.assert_allclose(res.xm, model.image_to_motion(x), rtol=1e-6)
    masks = np.ones_like(x)
    masks[:, : 28 * 14] = 0  # top half hidden
    occ = image_to_motion(x * masks, model, masks=masks, cem_iterations=5, cem_samples=8)
    assert occ.completions is not None and len(occ.completions) == 3
    vis = masks > 0.5
    np.testing.assert_allclose(occ.images[vis], (x * masks)[vis], atol=1e-6)  # visible pixels kept
    with pytest.raises(ValueError, match="masks"):
        image_to_motion(x, model, masks=np.ones((2, 784)))
    with pytest.raises(ValueError, match="images"):
        image_to_motion(np.full((2, 784), np.nan), model)


def test_run_config_from_cli_and_validation():
    from assocvae.cli import build_parser
    from assocvae.cli.run import config_from_args

    args = build_parser().parse_args(
        [
            "run",
            "--epochs",
            "7",
            "--latent-dim",
            "3",
            "--assoc-weight",
            "2",
            "--gmm-diag",
            "5,9",
            "--seeds",
            "0,1",
            "--no-gmm",
        ]
    )
    cfg = config_from_args(args)
    assert (cfg.epochs, cfg.latent_dim, cfg.assoc_weight) == (7, 3, 2.0)
    assert cfg.gmm_diag_candidates == (5, 9) and cfg.seeds == (0, 1) and cfg.gmm is False
    assert RunConfig().assoc_weight == 8.0  # the paper's value
    assert RunConfig().latent_dim == 16 and RunConfig.paper().latent_dim == 4  # the study's choice; the paper's
    with pytest.raises(ValueError, match="root"):
        RunConfig(source="unipen").validate()
    with pytest.raises(ValueError, match="seeds"):
        RunConfig(seeds=()).validate()
    # the paper preset: all of UniPen, balanced, 1000 epochs, the paper's model and GMM sizes; options override it
    cfg = config_from_args(
        build_parser().parse_args(
            [
                "run",
                "--preset",
                "paper",
                "--root",
                "/data/unipen",
            ]
        )
    )
    assert (cfg.source, cfg.root, cfg.max_per_class, cfg.augment_per_class) == ("unipen", "/data/unipen", None, 1200)
    assert (cfg.epochs, cfg.latent_dim, cfg.assoc_weight, cfg.w_v, cfg.w_m, cfg.batch_size) == (
        1000,
        4,
        8.0,
        50.0,
        1.0,
        64,
    )
    assert 350 in cfg.gmm_diag_candidates and 10 in cfg.gmm_full_candidates and cfg.early_stopping
    assert cfg.seeds == (0, 1, 2) and cfg.resume
    assert RunConfig.paper().root.endswith("unipen")
    assert config_from_args(build_parser().parse_args(["run", "--no-resume"])).resume is False
    with pytest.raises(ValueError, match="choose one"):
        config_from_args(build_parser().parse_args(["run", "--preset", "paper", "--quick"]))


def _uji_file(path: Path) -> Path:
    """A UJI Pen Characters v2 file written from synthetic strokes (8 writers, 5 classes, y down)."""
    samples = data.generate_synthetic(8, classes=list("0aceo"), seed=3, n_writers=8)
    lines = ["// synthetic letters in the UJI v2 format"]
    for k, s in enumerate(samples):
        xy = np.round(s.strokes[0] * np.array([1000.0, -1000.0]) + 5000).astype(int)
        lines += [
            f"WORD {s.label} trn_UJI_W{int(s.writer[-2:]) + 1:02d}-{k:02d}",
            "NUMSTROKES 1",
            f"POINTS {len(xy)} # " + " ".join(f"{x} {y}" for x, y in xy),
        ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_run_on_a_uji_file(tmp_path):
    uji = _uji_file(tmp_path / "ujipenchars2.txt")
    out = tmp_path / "uji-report"
    assert (
        main(
            [
                "run",
                "--quick",
                "--source",
                "uji",
                "--path",
                str(uji),
                "--classes",
                "0aceo",
                "--no-gmm",
                "--cem-images",
                "2",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["source"] == "uji"
    assert results["motion_quality"]["pairs"] == 40
    names = [s["name"] for s in results["scores"][0]]
    assert names == [
        "associative VAE",
        "associative VAE, ink-matched",
        "associative VAE, ink traced (default)",
        "VAE without association (lambda=0)",
        "ink traced, no learning",
        "nearest neighbour (pixels)",
        "class mean (oracle: true label given)",
    ]


def test_stages_run_and_are_replaced_on_their_own(quick_report, tmp_path):
    """A user runs the main job's stages one by one, replaces one, and gets the main job's numbers."""
    import shutil

    from assocvae.motions_gen import MotionPairs
    from assocvae.pipeline import FittedModel, evaluate_models, fit_models, generate_pairs, prepare_data

    out = tmp_path / "r"
    out.mkdir()
    for f in ("handwriting.npz", "pairs.npz"):
        shutil.copy(quick_report / f, out / f)
    cfg = RunConfig.quick(progress=False, gmm=False, compare_without_assoc=False, epochs=2, cem_images=0)
    data = prepare_data(cfg, out)
    motions = generate_pairs(cfg, out, data)  # the finished pairs file is reused as it is
    assert len(motions.pairs) == len(MotionPairs.load(quick_report / "pairs.npz"))
    fitted = fit_models(cfg, out, motions, seed=0)
    assert [m.name for m in fitted.models] == [
        "associative VAE",
        "associative VAE, ink-matched",
        "associative VAE, ink traced (default)",
        "ink traced, no learning",
        "nearest neighbour (pixels)",
        "class mean (oracle: true label given)",
    ]
    assert fitted.vae is fitted.model("associative VAE").model and fitted.histories["associative VAE"]["epochs"] == 2
    ev = evaluate_models(cfg, motions, fitted, per_sample=True)
    ref = {s["name"]: s for s in json.loads((quick_report / "results.json").read_text())["scores"][0]}
    for s in ev.scores[3:]:  # the rows that learn nothing are the main job's, bit for bit
        assert s.basis_error == ref[s.name]["basis_error"] and s.shape_mm == ref[s.name]["shape_mm"]
    assert set(ev.per_sample) == {m.name for m in fitted.models}
    # a model of one's own goes into the same table
    width = motions.pairs.xm.shape[1]
    fitted.models.append(FittedModel("zero motion", lambda x, _labels: np.zeros((len(x), width)), 0.0))
    row = evaluate_models(cfg, motions, fitted).scores[-1]
    assert row.name == "zero motion" and row.basis_error > ev.scores[2].basis_error
    with pytest.raises(KeyError, match="no model"):
        fitted.model("GMM full")


def test_the_traced_row_reuses_the_ink_matched_rows_search():
    from assocvae.pipeline._models import _InkMatched

    class CountingModel:
        calls = 0

        def image_to_motion(self, x):
            CountingModel.calls += 1
            return x[:, :3] * 2

    f = _InkMatched(CountingModel(), RunConfig.quick(ink_match=0), None)
    x = np.random.default_rng(0).random((4, 784))
    first = f(x)
    assert f(x) is first and CountingModel.calls == 1  # the same test array: computed once
    f(x.copy())
    assert CountingModel.calls == 2  # another array: computed again
