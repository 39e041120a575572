"""training/prior.py: the robot's prior drops the scene and nothing else, is trained once and
then read from the cache (one prior per robot, whatever its scene), starts a scene's training
from its weights, and a network of another size is refused."""

import numpy as np
import pytest
import torch
from robot_fixtures import SMALL_RUN, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.hashing import domain_hash
from cspace_geodesic.training import prior as prior_module
from cspace_geodesic.training.prior import (
    PRIOR_TRAIN,
    check_initial,
    prior_folder,
    robot_prior,
    scene_free,
)
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG, train_robot

SHORT = PRIOR_TRAIN.replace(min_iterations=30, max_iterations=30)


@pytest.fixture
def small_prior(monkeypatch):
    """The prior's banks at the test size (the default sizes cost minutes)."""
    monkeypatch.setattr(prior_module, "PRIOR_DATA",
                        prior_module.replace(prior_module.PRIOR_DATA, n_free=SMALL_RUN.n_free,
                                             n_boundary=SMALL_RUN.n_boundary))


def test_scene_free_keeps_the_robot_and_drops_the_scene():
    domain = robot_domain("panda")
    free = scene_free(domain)
    assert domain.robot.config.obstacles and not free.robot.config.obstacles
    np.testing.assert_array_equal(free.bounds, domain.bounds)
    assert free.resolution == domain.resolution and free.tolerance == domain.tolerance
    assert domain_hash(free) != domain_hash(domain)
    # a configuration that touches only the scene is free without it
    rng = np.random.default_rng(0)
    q = rng.uniform(domain.bounds[0], domain.bounds[1], size=(300, domain.dim))
    inside, without = domain.contains(q), free.contains(q)
    assert np.all(without[inside]) and np.any(without & ~inside)


def test_the_prior_is_trained_once_and_starts_training(tmp_path, small_prior, monkeypatch):
    domain = robot_domain("planar2")
    first = robot_prior(domain, tmp_path, progress=False, train=SHORT)
    folder = prior_folder(domain, SHORT, tmp_path)
    assert (folder / "model.pt").is_file()
    assert first.all_pairs
    calls = []
    monkeypatch.setattr(prior_module, "train_robot", lambda *a, **k: calls.append(1))
    again = robot_prior(domain, tmp_path, progress=False, train=SHORT)
    assert not calls  # read from the cache
    for k, v in first.model.state_dict().items():
        assert torch.equal(v, again.model.state_dict()[k])
    # another training configuration is another prior
    assert prior_folder(domain, SHORT.replace(max_iterations=31), tmp_path) != folder
    train = ROBOT_TRAIN_CONFIG.replace(min_iterations=1, max_iterations=1, select_every=0,
                                       learning_rate=1e-12)
    check_initial(first, train)
    run = train_robot(domain, SMALL_RUN, train, cache_dir=tmp_path, progress=False,
                      initial=first.model)
    for k, v in first.model.state_dict().items():  # one step at a vanishing rate: the prior's
        np.testing.assert_allclose(run.field.model.state_dict()[k].numpy(), v.numpy(),
                                   atol=1e-6)
    cold = train_robot(domain, SMALL_RUN, train, cache_dir=tmp_path, progress=False)
    assert any(not torch.allclose(cold.field.model.state_dict()[k], v, atol=1e-3)
               for k, v in first.model.state_dict().items())


def test_a_prior_of_another_network_is_refused(tmp_path, small_prior):
    domain = robot_domain("planar2")
    prior = robot_prior(domain, tmp_path, progress=False, train=SHORT)
    with pytest.raises(InputError, match="same network"):
        check_initial(prior, ROBOT_TRAIN_CONFIG.replace(width=64))
