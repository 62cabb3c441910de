"""Image sources, gray conversion, the patch bank and Proposition 1 (SPEC section 2)."""

import hashlib

import numpy as np
import pytest
import tifffile
from PIL import Image

from natural_control.images import BUILTIN_IMAGES, GrayImage, ImageSource, dead_leaves, load_source, to_gray
from natural_control.infra.errors import InputError

SPEC_WEIGHTS = np.array([0.2989, 0.5870, 0.1140])  # SPEC section 2, quoted to 4 digits


def test_gray_conversion_matches_rgb2gray_on_im2double():
    rgb = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255], [10, 200, 30]]], dtype=np.uint8)
    gray = to_gray(rgb)
    expected = (rgb / 255.0) @ SPEC_WEIGHTS
    np.testing.assert_allclose(gray, expected, atol=1.5e-4)
    assert gray[0, 3] == pytest.approx(1.0, abs=1e-12)  # MATLAB's weights sum to one
    rgba = np.concatenate([rgb, np.zeros((1, 5, 1), np.uint8)], axis=2)
    np.testing.assert_array_equal(to_gray(rgba), gray)  # alpha is ignored
    np.testing.assert_allclose(to_gray(np.array([[0, 65535, 32768]], np.uint16)), [[0, 1, 32768 / 65535]])
    np.testing.assert_allclose(to_gray(np.array([[0, 255, 51]], np.uint8)), [[0, 1, 0.2]])
    assert to_gray(np.array([[0.25]])).dtype == np.float64


def _png(path, array, mode=None):
    Image.fromarray(array, mode).save(path) if mode else Image.fromarray(array).save(path)
    return str(path)


def test_file_formats_read_to_the_same_gray(tmp_path):
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    expected = to_gray(rgb)[:30, :30]
    for name, array in [("rgb.png", rgb), ("rgba.png", np.dstack([rgb, np.full((30, 40), 7, np.uint8)]))]:
        img = load_source(_png(tmp_path / name, array)).images[0]
        np.testing.assert_array_equal(img.pixels, expected)
        assert img.original_size == (30, 40) and img.pixels.shape == (30, 30)
    pal = Image.fromarray(rgb).quantize(16)
    pal.save(tmp_path / "pal.png")
    np.testing.assert_array_equal(
        load_source(str(tmp_path / "pal.png")).images[0].pixels, to_gray(np.asarray(pal.convert("RGB")))[:30, :30]
    )
    g8 = rgb[:, :, 0]
    _png(tmp_path / "g.pgm", g8)
    np.testing.assert_array_equal(load_source(str(tmp_path / "g.pgm")).images[0].pixels, g8[:30, :30] / 255)
    g16 = rng.integers(0, 65536, (30, 40), dtype=np.uint16)
    Image.fromarray(g16).save(tmp_path / "g16.png")
    np.testing.assert_allclose(load_source(str(tmp_path / "g16.png")).images[0].pixels, g16[:30, :30] / 65535)
    rgb16 = rng.integers(0, 65536, (30, 40, 3), dtype=np.uint16)
    tifffile.imwrite(tmp_path / "c16.tif", rgb16)
    np.testing.assert_allclose(
        load_source(str(tmp_path / "c16.tif")).images[0].pixels, ((rgb16 / 65535) @ SPEC_WEIGHTS)[:30, :30], atol=1.5e-4
    )
    # 16-bit binary PPM (the Geisler-Perry format), written byte by byte: full 16-bit precision
    (tmp_path / "c16.ppm").write_bytes(b"P6\n# comment\n40 30\n65535\n" + rgb16.astype(">u2").tobytes())
    np.testing.assert_allclose(
        load_source(str(tmp_path / "c16.ppm")).images[0].pixels, ((rgb16 / 65535) @ SPEC_WEIGHTS)[:30, :30], atol=1.5e-4
    )
    Image.fromarray(rgb).save(tmp_path / "x.jpg", quality=95)
    assert np.abs(load_source(str(tmp_path / "x.jpg")).images[0].pixels - expected).mean() < 0.05


def test_folder_is_read_in_name_order(tmp_path):
    rng = np.random.default_rng(2)
    for name in ["b.png", "a.png", "c.tif"]:
        _png(tmp_path / name, rng.integers(0, 256, (24, 24), dtype=np.uint8)) if name.endswith(
            "png"
        ) else tifffile.imwrite(tmp_path / name, rng.random((24, 24)))
    (tmp_path / "notes.txt").write_text("not an image")
    assert [im.name for im in load_source(str(tmp_path)).images] == ["a.png", "b.png", "c.tif"]


def test_single_image_layout_follows_spec():
    src = load_source("builtin:camera")
    cells = src.cells(675, 19)  # q = ceil(sqrt(675)) = 26
    assert cells.shape == (675, 3)
    assert tuple(cells[0]) == (0, 0, 0) and tuple(cells[25]) == (0, 0, 25) and tuple(cells[26]) == (0, 1, 0)
    assert tuple(src.cells(10, 19)[5]) == (0, 1, 1)  # q = 4
    assert src.capacity(19) == (504 // 19) ** 2  # 512 cropped to 42 code patches of 12


def test_pooled_source_fills_images_in_order():
    src = load_source("builtin")
    assert [im.name for im in src.images] == list(BUILTIN_IMAGES)
    first = src.images[0].grid(19)
    cells = src.cells(first * first + 3, 19)
    assert tuple(cells[first]) == (0, 1, 0)
    assert [tuple(c) for c in cells[-3:]] == [(1, 0, 0), (1, 0, 1), (1, 0, 2)]
    assert src.capacity(19) >= 6075  # R = 22 of the capacity experiment


def test_builtin_set_satisfies_proposition_1():
    src = load_source("builtin")
    for patch in (19, 20):
        src.check_distinct(src.cells(src.capacity(patch), patch), patch)


def test_too_many_states_says_how_many_fit():
    with pytest.raises(InputError, match=r"holds at most 676 states"):
        load_source("builtin:camera").cells(677, 19)
    with pytest.raises(InputError, match=r"at most \d+ states"):
        load_source("builtin").cells(10**6, 19)


def test_bad_sources_give_clear_errors(tmp_path):
    with pytest.raises(InputError, match="neither an existing file"):
        load_source(str(tmp_path / "missing.png"))
    (tmp_path / "fake.png").write_text("hello")
    with pytest.raises(InputError, match="not an image"):
        load_source(str(tmp_path / "fake.png"))
    _png(tmp_path / "full.png", np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8))
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="could not be read"):
        load_source(str(tmp_path / "cut.png"))
    (tmp_path / "cut.ppm").write_bytes(b"P6\n40 30\n65535\n" + bytes(100))
    with pytest.raises(InputError, match="truncated"):
        load_source(str(tmp_path / "cut.ppm"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no image files"):
        load_source(str(tmp_path / "empty"))
    for spec in ["builtin:nope", "dead-leaves:abc", "dead-leaves:5", ""]:
        with pytest.raises(InputError):
            load_source(spec)
    small = load_source(
        _png(tmp_path / "small.png", np.random.default_rng(0).integers(0, 256, (30, 30), dtype=np.uint8))
    )
    with pytest.raises(InputError, match="holds at most 1 states"):
        small.cells(2, 19)


def test_flat_and_repeated_patches_are_refused(tmp_path):
    rng = np.random.default_rng(3)
    flat = rng.integers(0, 256, (48, 48), dtype=np.uint8)
    flat[12:24, 24:36] = 9
    src = load_source(_png(tmp_path / "flat.png", flat))
    with pytest.raises(InputError, match=r"flat.png' has a flat .*row 1, col 2"):
        src.check_distinct(src.cells(16, 12), 12)
    tile = rng.integers(0, 256, (12, 12), dtype=np.uint8)
    rep = np.tile(tile, (4, 4))
    rep[:12, :12] = rng.integers(0, 256, (12, 12))
    src = load_source(_png(tmp_path / "rep.png", rep))
    with pytest.raises(InputError, match=r"cell \(row 0, col 1\) .* cell \(row 0, col 2\) are identical"):
        src.check_distinct(src.cells(16, 12), 12)


def _spectrum_slope(img):
    """Log-log slope of the radially averaged power spectrum over half-octave bins."""
    n = img.shape[0]
    power = np.abs(np.fft.fft2(img - img.mean())) ** 2
    fy, fx = np.meshgrid(np.fft.fftfreq(n), np.fft.fftfreq(n), indexing="ij")
    radius = np.hypot(fx, fy)
    edges = 2.0 ** np.arange(np.log2(4 / n), np.log2(0.3), 0.5)  # above the image scale, below the noise floor
    centres = np.sqrt(edges[:-1] * edges[1:])
    means = [power[(radius >= a) & (radius < b)].mean() for a, b in zip(edges[:-1], edges[1:])]
    return np.polyfit(np.log(centres), np.log(means), 1)[0]


def test_dead_leaves_is_deterministic_with_power_law_spectrum():
    a = load_source("dead-leaves:256:7").images[0].pixels
    assert a.shape == (256, 256) and 0 <= a.min() and a.max() <= 1
    np.testing.assert_array_equal(a, load_source("dead-leaves:256:7").images[0].pixels)
    assert not np.array_equal(a, load_source("dead-leaves:256:8").images[0].pixels)
    slope = _spectrum_slope(load_source("dead-leaves:512:1").images[0].pixels)
    assert -2.3 < slope < -1.6, slope  # about 1/f^2
    src = load_source("dead-leaves:512")
    src.check_distinct(src.cells(src.capacity(19), 19), 19)


def test_image_source_from_python():
    rng = np.random.default_rng(4)
    src = ImageSource(
        "mine", [GrayImage.from_array("a", rng.random((40, 40))), GrayImage.from_array("b", rng.random((60, 50)))]
    )
    assert src.capacity(12) == 9 + 16


def _png_header(path, width, height):
    """A PNG that declares its size but holds no pixels: Pillow opens it lazily."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
        + chunk(b"IEND", b"")
    )
    return str(path)


def test_an_image_over_the_pixel_limit_names_its_size_and_the_way_to_raise_it(tmp_path, monkeypatch):
    from PIL import Image

    mid = _png_header(tmp_path / "mid.png", 10000, 10000)  # over Pillow's limit, under twice it: Pillow warns
    with pytest.raises(
        InputError,
        match=r"10000 x 10000 = 100,000,000 pixels, more than the limit of 89,478,485; "
        r"set NATURAL_CONTROL_MAX_PIXELS=100000000",
    ):
        load_source(mid)
    big = _png_header(tmp_path / "big.png", 14000, 14000)  # over twice Pillow's limit: Pillow refuses to open it
    with pytest.raises(InputError, match=r"more pixels than Pillow opens \(Image size \(196000000 pixels\)"):
        load_source(big)
    monkeypatch.setenv("NATURAL_CONTROL_MAX_PIXELS", "196000000")
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", None)  # the user's choice for Pillow is honoured, never changed
    with pytest.raises(InputError, match="could not be read"):  # past both limits: read, and found truncated
        load_source(big)
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 89_478_485)
    monkeypatch.setenv("NATURAL_CONTROL_MAX_PIXELS", "100")
    with pytest.raises(InputError, match="more than the limit of 100"):
        load_source(_png(tmp_path / "small.png", np.zeros((20, 20), dtype=np.uint8)))


# SHA-256 of the pixels of dead-leaves:2844:0 (the paper-scale source, whose results the README
# reports) and dead-leaves:760:1 as natural-control 0.1.0 draws them: a faster
# generator must draw the very same images, or results at paper scale stop being comparable.
DEAD_LEAVES_DIGESTS = {
    (2844, 0): "f0bf4be666ac98102cd0fcb402707d7f55360eda53db705de306268015a8a408",
    (760, 1): "a990d97c0d1520ebb79db7208520d665b738c9d03a1107e0070025d1df064f4f",
}


def assert_published(pixels: np.ndarray, side: int, seed: int) -> None:
    assert pixels.dtype == np.float64 and pixels.shape == (side, side)
    assert hashlib.sha256(pixels.tobytes()).hexdigest() == DEAD_LEAVES_DIGESTS[side, seed]


def test_dead_leaves_draws_the_published_paper_image(paper_image):  # the shared draw of the test run
    assert_published(paper_image.images[0].pixels, 2844, 0)


def test_dead_leaves_draws_the_published_small_image():
    assert_published(load_source("dead-leaves:760:1").images[0].pixels, 760, 1)


def test_dead_leaves_too_large_for_memory_is_refused_before_drawing():
    with pytest.raises(
        InputError,
        match=r"a 99999999999 x 99999999999 dead-leaves image needs about .* of memory; "
        r"this machine has .* free",
    ):
        dead_leaves(99999999999)


def _never_drawn(side, seed=0):
    raise AssertionError(f"dead-leaves:{side}:{seed} was drawn")


@pytest.mark.parametrize(
    "args",
    [
        ["represent", "--representation", "sparse-x64", "--states", "27", "--out", "{tmp}/phi.npy"],
        ["run", "capacity", "--representations", "sparse-x64", "--radius", "1", "--out", "{tmp}/out"],
        ["images"],
    ],
)
def test_a_generated_image_is_sized_without_drawing_it(tmp_path, monkeypatch, capsys, args):
    """What a request on a dead-leaves image needs is known from its side: a request too big is
    refused before the minutes its drawing would take."""
    from natural_control.cli import main
    from natural_control.images import sources

    monkeypatch.setattr(sources, "dead_leaves", _never_drawn)
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path / "cache"))
    spec = "dead-leaves:99999999999:7"
    source = load_source(spec)
    assert (source.images[0].original_size, source.capacity(19)) == ((99999999999,) * 2, (99999999996 // 19) ** 2)
    command = [arg.format(tmp=tmp_path) for arg in args] + (["--images", spec] if args != ["images"] else [spec])
    if args == ["images"]:
        assert main(command) == 0 and "99999999999 x 99999999999" in capsys.readouterr().out
        return
    assert main(command) == 2
    assert "PB of memory; this machine has" in capsys.readouterr().err
    assert not any(tmp_path.glob("out/*")) and not (tmp_path / "phi.npy").exists()


def test_drawing_a_generated_image_counts_in_a_request_until_it_is_drawn():
    from natural_control.images import dead_leaves_bytes
    from natural_control.representations import design_needs, get_representation

    source = load_source("dead-leaves:612:11")
    image, raw = source.images[0], get_representation("raw")
    before = design_needs(source, raw, 27, cache=None)
    assert image.pixels.shape == (612, 612)  # drawn now
    after = design_needs(source, raw, 27, cache=None)
    assert before.memory - after.memory > 0 and before.memory > dead_leaves_bytes(612)  # dead_leaves' own need


def test_the_images_table_keeps_its_columns_apart_and_notes_an_image_over_the_pixel_limit(capsys):
    from natural_control.cli import main

    assert main(["images", "dead-leaves:99999999999"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header, row = lines[1], lines[2]
    assert header.split("  ")[0] == "image" and len(row.split()) == len(header.split()) - 1  # "used side" is two words
    for column in ("height x width", "used side", "cells@19", "cells@20"):
        end = header.index(column) + len(column)  # right-aligned numbers end where their heading ends
        assert row[end - 1] != " " and (end == len(row) or row[end] == " "), column
    assert any(
        line.startswith("note: dead-leaves:99999999999:0 has 9,999,999,999,800,000,000,001 pixels") for line in lines
    )


def test_a_generated_source_still_held_is_not_drawn_again_however_many_others_came_since():
    held = load_source("dead-leaves:300:7")
    for side in range(301, 311):  # more sources than the few kept unheld
        load_source(f"dead-leaves:{side}")
    assert load_source("dead-leaves:300:7") is held
