"""The tune and test splits: disjoint, large enough, every scene loads; dead-leaves scenes."""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from smm_gym import dead_leaves
from smm_gym.evaluation import splits
from smm_gym.textures import load_texture


def test_the_splits_are_disjoint_and_every_photograph_has_a_side():
    splits.check_disjoint()
    tune, test = splits.TUNE, splits.TEST
    assert not set(tune.scenes(50)) & set(test.scenes(50))
    assert not set(tune.start_seeds) & set(test.start_seeds[:1000])  # ranges: first seeds too
    assert tune.start_seeds.stop <= test.start_seeds.start


def test_the_test_split_holds_ten_scenes_three_of_them_photographs():
    scenes = splits.TEST.scenes()
    assert len(scenes) >= 10 and len(splits.TEST.photographs) >= 3
    assert all(splits.split_of_scene(s) == "test" for s in scenes)
    assert all(splits.split_of_scene(s) == "tune" for s in splits.TUNE.scenes())
    assert splits.split_of_scene("my_photo.png") is None


def test_a_shared_scene_is_refused(monkeypatch):
    monkeypatch.setattr(splits, "TEST", dataclasses.replace(splits.TEST, photographs=("camera",)))
    with pytest.raises(ValueError, match="share"):
        splits.check_disjoint()


@pytest.mark.parametrize("scene", splits.TEST.scenes(1) + splits.TUNE.scenes(1))
def test_every_scene_loads(scene):
    grey = load_texture(scene)
    assert grey.dtype == np.uint8 and min(grey.shape) >= 100 and grey.std() > 5


def test_bad_split_arguments():
    with pytest.raises(ValueError, match="unknown split 'train'"):
        splits.get_split("train")
    with pytest.raises(ValueError, match="dead_leaves"):
        splits.TEST.scenes(-1)
    with pytest.raises(ValueError, match="start index"):
        splits.TUNE.start_seed(len(splits.TUNE.start_seeds))


def test_dead_leaves_are_seeded_scenes():
    a, b = dead_leaves.dead_leaves(3, size=128), dead_leaves.dead_leaves(4, size=128)
    np.testing.assert_array_equal(a, dead_leaves.dead_leaves(3, size=128))
    assert a.shape == (128, 128) and not np.array_equal(a, b)
    colour = load_texture("dead-leaves-colour-3", 3)
    assert colour.shape == (512, 512, 3) and not np.array_equal(colour[..., 0], colour[..., 1])
    with pytest.raises(ValueError, match="seed"):
        dead_leaves.dead_leaves(-1)


def test_dead_leaves_radii_follow_the_power_law():
    r = dead_leaves.radii(np.random.default_rng(0), 20000, 2.0, 128.0)
    c = 1 / (2.0**-2 - 128.0**-2)
    cdf = lambda x: c * (2.0**-2 - np.asarray(x) ** -2)  # noqa: E731, P(R <= x) for p ~ r^-3
    assert stats.kstest(r, cdf).pvalue > 0.01


def test_dead_leaves_have_a_photograph_power_spectrum():
    """Scale invariance: the radial power spectrum falls as about 1 / f^2 (slope -2 to -3
    for a finite range of radii), as photographs' do."""
    image = dead_leaves.dead_leaves(0).astype(float)
    power = np.abs(np.fft.fftshift(np.fft.fft2(image - image.mean()))) ** 2
    y, x = np.indices(power.shape)
    radius = np.hypot(x - 256, y - 256).astype(int).ravel()
    radial = np.bincount(radius, power.ravel()) / np.bincount(radius)
    f = np.arange(4, 128)
    slope = np.polyfit(np.log(f), np.log(radial[4:128]), 1)[0]
    assert -3.2 < slope < -1.8


def test_test_cells_hold_test_scenes_and_seeds_only():
    from smm_gym.evaluation.parallax_starts import load
    from smm_gym.evaluation.scenarios import SCENARIOS, SCENE_CELL_SCENES

    cells = [s for name, s in SCENARIOS.items() if name.startswith("test-")]
    scene_cells = len(SCENE_CELL_SCENES["test"]) + len(load()["test"])
    assert len(cells) == 1 + 2 * len(splits.TEST.scenes()) + scene_cells
    for cell in cells:
        assert all(e.seed in splits.TEST.start_seeds for e in cell.episodes(count=60))
        scene = cell.env_kwargs.get("texture", cell.env_kwargs.get("scene"))
        assert scene is None or splits.split_of_scene(scene) == "test"
    for cell in (s for name, s in SCENARIOS.items() if name.startswith("tune-")):
        scene = cell.env_kwargs.get("texture", cell.env_kwargs.get("scene"))
        assert splits.split_of_scene(scene) == "tune", cell.name
    tune_shells = SCENARIOS["shells"]
    assert all(e.seed in splits.TUNE.start_seeds for e in tune_shells.episodes())
    test_shells = SCENARIOS["test-shells-text"].offsets
    assert not any(np.allclose(a, b) for a in tune_shells.offsets for b in test_shells)


def test_sampled_scenes_are_the_split_s_own_and_seeded():
    draw = splits.TUNE.sample_scenes(np.random.default_rng(1), 400)
    assert draw == splits.TUNE.sample_scenes(np.random.default_rng(1), 400)
    assert all(splits.split_of_scene(s) == "tune" for s in draw)
    share = np.mean([s.startswith("dead-leaves") for s in draw])
    assert 0.68 < share < 0.82  # 0.75 by default
    assert len(set(draw)) > 250  # fresh dead-leaves seeds, the photographs repeat
    test = splits.TEST.sample_scenes(np.random.default_rng(1), 50)
    assert all(splits.split_of_scene(s) == "test" for s in test)
    with pytest.raises(ValueError, match="scene count"):
        splits.TUNE.sample_scenes(np.random.default_rng(1), 0)
    with pytest.raises(ValueError, match="dead_leaves_share"):
        splits.TEST.sample_scenes(np.random.default_rng(1), 5, dead_leaves_share=1.5)


def test_a_scene_of_the_other_split_is_refused():
    splits.TUNE.check_scenes(["camera", "dead-leaves-3", "my_photo.png"])
    with pytest.raises(ValueError, match="'dead-leaves-1000000' is a test-split scene"):
        splits.TUNE.check_scenes(["camera", "dead-leaves-1000000"])
