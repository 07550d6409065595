import cv2
import numpy as np
import pytest

from smm_gym.textures import TEXTURE_NAMES, load_texture


@pytest.mark.parametrize("name", TEXTURE_NAMES)
def test_named_textures(name):
    grey, rgb = load_texture(name, 1), load_texture(name, 3)
    assert grey.dtype == np.uint8 and grey.ndim == 2 and min(grey.shape) >= 100
    assert rgb.shape == (*grey.shape, 3) and rgb.dtype == np.uint8
    assert grey.std() > 5  # real content, not a constant
    np.testing.assert_array_equal(load_texture(name), grey)  # deterministic


def test_path_and_array(tmp_path):
    image = np.zeros((20, 30, 3), np.uint8)
    image[..., 0] = 200  # red in RGB
    path = tmp_path / "red.png"
    cv2.imwrite(str(path), image[..., ::-1])
    loaded = load_texture(path, 3)
    assert loaded.shape == (20, 30, 3) and tuple(loaded[0, 0]) == (200, 0, 0)
    assert load_texture(str(path)).shape == (20, 30)
    np.testing.assert_array_equal(load_texture(np.full((4, 4), 0.5)), np.full((4, 4), 128))


@pytest.mark.parametrize(
    "spec, error, message",
    [
        ("no-such-texture", ValueError, "unknown texture 'no-such-texture'"),
        ("missing.png", FileNotFoundError, "does not exist"),
        (np.zeros((4, 4, 2), np.uint8), ValueError, "shape"),
        (np.full((4, 4), 2.0), ValueError, r"\[0, 1\]"),
        (np.zeros((4, 4), np.int64), ValueError, "dtype"),
    ],
)
def test_bad_textures(spec, error, message):
    with pytest.raises(error, match=message):
        load_texture(spec)


def test_unreadable_file(tmp_path):
    path = tmp_path / "broken.png"
    path.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="not an image"):
        load_texture(path)
