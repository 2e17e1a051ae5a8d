import dataclasses
import time

import pytest
import torch

from racer_real.actor.config import actor_preset
from racer_real.actor.decode import decode_waypoints
from racer_real.actor.model import MultiViewTransformer, count_parameters, crop_windows
from racer_real.actor.render import Cube, view_matrices


def _inputs(config, batch=2, lang_len=12, lang_dim=384, seed=0):
    g = torch.Generator().manual_seed(seed)
    V, S = len(config.views), config.image_size_px
    return dict(images=torch.rand(batch, V, 7, S, S, generator=g), proprio=torch.rand(batch, 9, generator=g),
                lang=torch.randn(batch, lang_len, lang_dim, generator=g),
                lang_mask=torch.arange(lang_len)[None].expand(batch, -1) < torch.tensor([[lang_len], [5]])[:batch])


def test_heads_have_rvt_shapes(ci_config):
    torch.manual_seed(0)
    model = MultiViewTransformer(ci_config, 384).eval()
    out = model(**_inputs(ci_config))
    S, V = ci_config.image_size_px, len(ci_config.views)
    assert out["heatmap"].shape == (2, V, S, S) and out["rotation"].shape == (2, 3, 72)
    assert out["gripper"].shape == (2, 2) and out["collision"].shape == (2, 2)


def test_padded_language_tokens_are_masked(ci_config):
    torch.manual_seed(0)
    model = MultiViewTransformer(ci_config, 384).eval()
    x = _inputs(ci_config)
    with torch.no_grad():
        ref = model(**x)
        garbage = dict(x, lang=torch.where(x["lang_mask"][..., None], x["lang"], torch.full_like(x["lang"], 1e3)))
        out = model(**garbage)
        short = model(**{k: v[1:] for k, v in x.items()})  # the second text alone, less padding around it
        trimmed = model(**dict({k: v[1:] for k, v in x.items()}, lang=x["lang"][1:, :5], lang_mask=x["lang_mask"][1:, :5]))
    for key in ref:
        assert torch.allclose(out[key], ref[key], atol=1e-5), key
        assert torch.allclose(trimmed[key], short[key], atol=1e-5), key
    assert not torch.allclose(model(**dict(x, lang=x["lang"] + 1.0))["rotation"], ref["rotation"])  # real tokens matter


def _paper_forward(config):
    torch.manual_seed(0)
    model = MultiViewTransformer(config, 384).eval()
    with torch.inference_mode():
        t0 = time.perf_counter()
        out = model(**_inputs(config, batch=1, lang_len=30))
        wp = decode_waypoints(out, view_matrices(config.views), Cube(config.bounds))[0]
    return model, out, wp, time.perf_counter() - t0


def test_paper_widths_forward_on_cpu_with_fewer_layers():
    paper = actor_preset("paper")
    model, out, wp, _ = _paper_forward(dataclasses.replace(paper, per_view_layers=1, joint_layers=1))
    assert out["heatmap"].shape == (1, 5, 220, 220)
    assert torch.isfinite(out["heatmap"]).all() and paper.bounds.contains(wp.position, margin_m=0.2)


@pytest.mark.slow
def test_paper_config_forward_pass_runs_on_cpu():
    model, out, wp, seconds = _paper_forward(actor_preset("paper"))
    assert 30e6 < count_parameters(model) < 45e6  # RVT's MVT is ~36M
    assert torch.isfinite(out["rotation"]).all()
    print(f"paper forward on CPU: {seconds:.1f} s, {count_parameters(model) / 1e6:.1f}M parameters")


def test_local_rotation_features_pool_where_the_focus_points(ci_config):
    config = dataclasses.replace(ci_config, local_rotation_features=True)
    torch.manual_seed(0)
    model = MultiViewTransformer(config, 384).eval()
    x = _inputs(config)
    B, V, S = 2, len(config.views), config.image_size_px
    corner, centre = torch.zeros(B, V, S, S), torch.zeros(B, V, S, S)
    corner[..., 2, 2], centre[..., S // 2, S // 2] = 1.0, 1.0
    with torch.no_grad():
        free, at_corner, at_centre = model(**x), model(**x, focus=corner), model(**x, focus=centre)
    assert torch.equal(at_corner["heatmap"], free["heatmap"])  # the focus only feeds the global head
    assert not torch.allclose(at_corner["rotation"], at_centre["rotation"])
    # Off (RVT's head, and every checkpoint written before the option), the focus is ignored.
    plain = MultiViewTransformer(ci_config, 384).eval()
    with torch.no_grad():
        assert torch.equal(plain(**x, focus=corner)["rotation"], plain(**x)["rotation"])


def test_crop_windows_centre_on_the_pixel_and_pad_with_zeros():
    images = torch.arange(2 * 3 * 10 * 10, dtype=torch.float32).view(2, 3, 10, 10) + 1
    crops = crop_windows(images, torch.tensor([[5, 4], [0, 9]]), 4)
    assert crops.shape == (2, 3, 4, 4)
    assert torch.equal(crops[0], images[0, :, 3:7, 2:6])  # pixel (2, 2) of the window is the centre
    assert torch.equal(crops[1, :, 2:, :3], images[1, :, 0:2, 7:10])  # top-right corner: the rest is padding
    assert (crops[1, :, :2] == 0).all() and (crops[1, :, :, 3] == 0).all()


def test_rotation_crop_reads_only_the_window_where_the_focus_points(ci_config):
    config = dataclasses.replace(ci_config, rotation_crop_px=8)
    torch.manual_seed(0)
    model = MultiViewTransformer(config, 384).eval()
    x = _inputs(config)
    B, V, S = 2, len(config.views), config.image_size_px
    assert S == 32
    centre, corner = torch.zeros(B, V, S, S), torch.zeros(B, V, S, S)
    centre[..., 8, 8], corner[..., S - 3, S - 3] = 1.0, 1.0  # windows: rows/cols 4..11 and 25..32
    far, near = x["images"].clone(), x["images"].clone()
    far[..., 16:, 16:] = 0.0  # outside the centre's window in every view
    near[..., 6:10, 6:10] = 0.0  # inside it
    with torch.no_grad():
        crop = model.crop_encoder(crop_windows(x["images"].flatten(0, 1), model._crop_centres(None, centre), 8))
        crop_far = model.crop_encoder(crop_windows(far.flatten(0, 1), model._crop_centres(None, centre), 8))
        crop_near = model.crop_encoder(crop_windows(near.flatten(0, 1), model._crop_centres(None, centre), 8))
        at_centre, at_corner = model(**x, focus=centre), model(**x, focus=corner)
    assert torch.equal(crop, crop_far) and not torch.allclose(crop, crop_near)
    assert torch.equal(at_centre["heatmap"], at_corner["heatmap"])  # the crop only feeds the global head
    assert not torch.allclose(at_centre["rotation"], at_corner["rotation"])  # and follows the focus
    model.train()  # training jitters the centre by up to two pixels, never outside the image
    edge = torch.zeros(B, V, S, S)
    edge[..., 0, S - 1] = 1.0
    for _ in range(20):
        c = model._crop_centres(None, edge)
        assert (c >= 0).all() and (c < S).all() and (c[:, 0] <= 2).all() and (c[:, 1] >= S - 3).all()


def test_language_film_brings_the_text_into_the_per_view_layers(ci_config):
    # Without joint layers the plain MVT's heatmap cannot see the text; with FiLM it does.
    no_joint = dataclasses.replace(ci_config, joint_layers=0)
    x = _inputs(no_joint)
    other_text = dict(x, lang=torch.roll(x["lang"], 1, dims=0), lang_mask=x["lang_mask"])
    torch.manual_seed(0)
    plain = MultiViewTransformer(no_joint, 384).eval()
    film_config = dataclasses.replace(no_joint, language_film=True)
    film = MultiViewTransformer(film_config, 384).eval()
    missing, unexpected = film.load_state_dict(plain.state_dict(), strict=False)
    assert set(missing) == {"film.weight", "film.bias"} and not unexpected
    with torch.no_grad():
        assert torch.equal(plain(**x)["heatmap"], plain(**other_text)["heatmap"])
        # Zero-initialised, FiLM starts as the plain model ...
        assert torch.allclose(film(**x)["heatmap"], plain(**x)["heatmap"], atol=1e-6)
        torch.nn.init.normal_(film.film.weight, std=0.1)
        # ... and once trained, each text conditions every view's heatmap.
        a, b = film(**x)["heatmap"], film(**other_text)["heatmap"]
    assert not torch.allclose(a[0], b[0]) and not torch.allclose(a[1], b[1])
