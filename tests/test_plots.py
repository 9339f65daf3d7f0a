"""deposit.png: what the particle panel shows and says, for a scene with a collector (capture) and without
one (coagulation: agglomerates coloured, captioned with their count and sizes), on hand-built states."""
import types

import numpy as np
import pytest

from agglo.output import caption, cluster_stats, particle_groups, plots

PALETTE = np.array([(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.6, 0.0)])


def test_cluster_stats_of_a_hand_count():
    # 5 singles, 3 doublets, 1 of 7: 9 clusters, 4 agglomerates of mean size (3 * 2 + 7) / 4 = 3.25
    assert cluster_stats({1: 5, 2: 3, 7: 1}) == (9, 4, 3.25, 7)
    assert cluster_stats({"1": 4}) == (4, 0, None, 1)                  # summary.json keys are strings


def test_caption_says_capture_only_with_a_collector():
    stats = dict(deposited=3, particles_injected=10, particles_alive=18,
                 agglomerate_size_distribution={1: 5, 2: 3, 7: 1})
    assert caption(stats, True).startswith("deposit: 3 of 10 captured")
    text = caption(stats, False)
    assert "captured" not in text
    assert "18 particles in 9 clusters" in text
    assert "4 agglomerate(s) of >= 2 particles: mean size 3.25, largest 7" in text
    assert "no agglomerate" in caption(dict(stats, agglomerate_size_distribution={1: 18}), False)


def test_particle_groups_without_a_collector_colour_each_agglomerate():
    ids = np.array([0, 0, 1, 2, 2, 2, 3, -1])                    # the last particle is dead
    alive = ids >= 0
    (single, grey, _), (member, colours, label) = particle_groups(
        alive, dict(agglomerate=ids, deposited=np.zeros(8, bool)), False, PALETTE)
    assert single.tolist() == [False, False, True, False, False, False, True, False] and grey == "0.85"
    assert member.tolist() == [True, True, False, True, True, True, False, False] and "agglomerate" in label
    # agglomerates 0 and 2 are the first and second of >= 2 particles: the palette's first two colours
    assert np.array_equal(colours, PALETTE[[0, 0, 1, 1, 1]])


def test_particle_groups_with_a_collector_colour_the_deposit():
    ids = np.array([0, 0, 1, 2])
    dep = np.array([True, True, False, False])
    (free, _, free_label), (member, _, label) = particle_groups(
        np.ones(4, bool), dict(agglomerate=ids, deposited=dep), True, PALETTE)
    assert free.tolist() == [False, False, True, True] and free_label == "free particle"
    assert member.tolist() == dep.tolist() and label.startswith("deposited")


def orange_pixels(path):
    import matplotlib.image
    img = matplotlib.image.imread(path)[..., :3]
    orange = np.array([1.0, 0.498, 0.055])                       # tab10's second colour: agglomerate 2's
    return int((np.abs(img - orange).max(axis=-1) < 0.03).sum())


@pytest.mark.parametrize("pairs_bonded", [True, False])
def test_coagulation_png_shows_the_agglomerates(tmp_path, pairs_bonded):
    """Rendered: two bonded doublets and two single spheres in a box without walls. The second doublet is
    drawn orange (the palette's second colour, used by nothing else in the figure); with no bond nothing is."""
    pytest.importorskip("matplotlib")
    x = np.array([[4, 4, 5], [8, 4, 5], [4, 14, 5], [8, 14, 5], [15, 9, 5], [15, 16, 5]], float) * 1e-6
    ids = np.array([0, 0, 1, 1, 2, 3]) if pairs_bonded else np.arange(6)
    sizes = np.bincount(np.bincount(ids))
    stats = dict(deposited=0, particles_injected=6, particles_alive=6,
                 agglomerate_size_distribution={k: int(v) for k, v in enumerate(sizes) if v},
                 coordination_number_distribution={0: 6}, fractal_dimension={})
    sysm = types.SimpleNamespace(alive=np.ones(6, bool), r=np.full(6, 2e-6), x=x, lo=np.zeros(3),
                                 hi=np.full(3, 2e-5), wgeom=np.zeros((0, 8)))
    path = tmp_path / "deposit.png"
    plots(str(path), sysm, stats, dict(agglomerate=ids, deposited=np.zeros(6, bool)))
    n = orange_pixels(path)
    assert (n > 500) if pairs_bonded else (n == 0), n
