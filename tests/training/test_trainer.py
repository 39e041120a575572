import numpy as np
import pytest

import cspace_geodesic as cg
from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.data.sources import DataSource, FixedData
from cspace_geodesic.field.methods import METHODS, FieldMethod
from cspace_geodesic.field.model import GeodesicModel
from cspace_geodesic.training.trainer import BatchSampler, seeded_model

GOAL = np.array([-0.5, 0.5])


@pytest.mark.slow
def test_convex_physics_only_learns_euclidean_distance(domains):
    run = cg.train_polygon(domains["convex"], GOAL, 0, 0.0,
                           cg.TrainConfig(seed=0, max_iterations=400, min_iterations=400),
                           progress=False)
    assert run.result.iterations == 400
    assert run.metrics.e_distance < 0.01  # measured 0.0011 (seed 0)
    assert run.metrics.e_boundary < 0.01


@pytest.mark.slow
def test_data_beats_physics_only_on_the_non_convex_domain(domains):
    config = cg.TrainConfig(seed=0, max_iterations=600, min_iterations=600)
    physics = cg.train_polygon(domains["non_convex"], GOAL, 0, 0.0, config, progress=False)
    data = cg.train_polygon(domains["non_convex"], GOAL, 100, 0.0, config, progress=False)
    assert physics.metrics.e_distance > 1.0  # the wall is ignored without data
    assert data.metrics.e_distance < 0.5
    assert data.metrics.mean_abs_distance < 0.5 * physics.metrics.mean_abs_distance


class NanOnce(DataSource):
    """Real data, except batches of NaN distances at chosen calls (``at``: one or several)."""

    def __init__(self, data: Dataset, at: int | tuple[int, ...]) -> None:
        self.inner, self.calls = FixedData(data), 0
        self.at = (at,) if isinstance(at, int) else at

    def batch(self, size, rng):
        self.calls += 1
        b = self.inner.batch(size, rng)
        if self.calls in self.at:
            return Dataset(b.points, np.full_like(b.distance, np.nan), b.gradient)
        return b


def test_nan_loss_rolls_back_and_lowers_the_learning_rate(domains, caplog):
    d = domains["non_convex"]
    ref = cg.ExactPolygonReference(d, GOAL)
    data = cg.sample_dataset(d, ref, 10, np.random.default_rng(0))
    config = cg.TrainConfig(seed=0, max_iterations=30, min_iterations=30, window=10)
    field, result = cg.train_field(d, GOAL, NanOnce(data, at=15), config, progress=False)
    assert result.rollbacks == 1 and result.iterations == 30
    assert np.isfinite(result.final_loss)
    assert np.all(np.isfinite(field.distance(data.points)))
    assert "rolled back" in caplog.text


def test_each_rollback_to_the_same_state_halves_the_learning_rate_again(domains):
    """Two NaN batches in a row (calls 15 and 16): both roll back to the state of step 10;
    the learning rate must be 1/4 of the start, not 1/2 twice (the state's own rate halved
    each time, which made a run that diverges at once after its good state diverge the same
    way until it gave up: issue 28's sweep, comb, at a data weight of 1000)."""
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    config = cg.TrainConfig(seed=0, max_iterations=30, min_iterations=30, window=10)
    _, result = cg.train_field(d, GOAL, NanOnce(data, at=(15, 16)), config, progress=False)
    assert result.rollbacks == 2 and result.iterations == 30
    assert result.learning_rate == pytest.approx(config.learning_rate / 4)


def test_rollback_drops_the_losses_of_the_discarded_steps(domains):
    """The NaN batch comes at step 15; the state kept is that of step 10 (window 10): steps
    11-14 are undone, so their losses leave the convergence history, which then holds exactly
    the losses of the weights the field has."""
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    config = cg.TrainConfig(seed=0, max_iterations=30, min_iterations=30, window=10)
    _, clean = cg.train_field(d, GOAL, FixedData(data), config, progress=False)
    _, rolled = cg.train_field(d, GOAL, NanOnce(data, at=15), config, progress=False)
    assert rolled.rollbacks == 1 and rolled.iterations == len(rolled.losses) == 30
    assert rolled.losses[:10] == clean.losses[:10]  # the same steps up to the kept state
    undone = set(clean.losses[10:14])  # what steps 11-14 measured before the rollback undid them
    assert not undone & set(rolled.losses), "losses of undone steps are still in the history"
    assert "losses" not in rolled.to_json()


def test_same_seed_same_numbers(domains):
    config = cg.TrainConfig(seed=3, max_iterations=20, min_iterations=20)
    a = cg.train_polygon(domains["non_convex"], GOAL, 10, 0.1, config, progress=False)
    b = cg.train_polygon(domains["non_convex"], GOAL, 10, 0.1, config, progress=False)
    assert a.metrics == b.metrics
    np.testing.assert_array_equal(a.dataset.distance, b.dataset.distance)


def test_infinite_data_turns_physics_off(domains):
    config = cg.TrainConfig(seed=0, max_iterations=5, min_iterations=5)
    run = cg.train_polygon(domains["non_convex"], GOAL, None, 0.0, config, progress=False)
    assert run.dataset is None
    assert run.field.config.use_physics is False
    assert run.result.final_terms["eikonal"] == 0 and run.result.final_terms["data"] > 0


def test_bad_training_inputs(domains):
    config = cg.TrainConfig(max_iterations=5, min_iterations=5)
    with pytest.raises(cg.InputError, match="outside the domain"):
        cg.train_polygon(domains["non_convex"], np.array([0.0, 0.5]), 10, 0.0, config)
    with pytest.raises(cg.InputError, match="--data"):
        cg.train_polygon(domains["non_convex"], GOAL, -3, 0.0, config)
    with pytest.raises(cg.InputError, match="--noise"):
        cg.train_polygon(domains["non_convex"], GOAL, 3, -0.5, config)
    with pytest.raises(cg.InputError, match="max_iterations"):
        cg.TrainConfig(max_iterations=10, min_iterations=100)


@pytest.mark.parametrize("name, step", [(name, step) for name in sorted(METHODS)
                                        for step in ("closed_form", "autograd")])
def test_every_registered_method_trains(domains, name, step):
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    config = cg.TrainConfig(method=name, training_step=step, seed=0, max_iterations=5,
                            min_iterations=5, window=5, width=16, layers=2)
    field, result = cg.train_field(d, GOAL, FixedData(data), config, progress=False)
    assert type(field.model) is METHODS[name].model_class
    assert result.iterations == 5 and np.isfinite(result.final_loss)
    assert result.final_terms["eikonal"] > 0 and result.final_terms["data"] > 0
    assert (result.final_terms["soner"] == 0) == (name == "speed")  # speed: no Soner term


def test_a_method_added_to_the_registry_trains_with_autograd(domains, monkeypatch):
    class PlainModel(GeodesicModel):
        pass

    monkeypatch.setitem(METHODS, "plain", FieldMethod(
        "plain", "Soner losses, autograd only", PlainModel, None, uses_speed=False,
        physics_terms=METHODS["soner"].physics_terms))
    config = cg.TrainConfig(method="plain", training_step="autograd", seed=0, max_iterations=5,
                            min_iterations=5, window=5, width=16, layers=2)
    field, result = cg.train_field(domains["convex"], GOAL, NoData(), config, progress=False)
    assert type(field.model) is PlainModel and result.iterations == 5
    # the same losses as the Soner method: the registry entry is all that differs
    _, soner = cg.train_field(domains["convex"], GOAL, NoData(),
                              config.replace(method="soner"), progress=False)
    assert result.final_terms == soner.final_terms


class NoData(DataSource):
    def batch(self, size, rng):
        return None


def test_bellman_anchors_are_drawn_after_the_data_batch(domains):
    """With the Bellman term, the paper's parts are drawn exactly as without it, then the
    anchors' indices into the step pool."""
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    plain = cg.TrainConfig(batch_interior=7, batch_boundary=5, batch_data=4)
    config = plain.replace(weight_bellman=1.0, batch_bellman=6, bellman_pool=50)
    model = seeded_model(d.bounds, config)
    batch, steps = BatchSampler(d, GOAL, FixedData(data), config).draw(
        model, 0, np.random.default_rng(9))
    base, _ = BatchSampler(d, GOAL, FixedData(data), plain).draw(
        model, 0, rng := np.random.default_rng(9))
    index = rng.integers(50, size=6)
    assert list(batch.points) == ["interior", "boundary", "data", "bellman"]
    for name in ("interior", "boundary", "data"):
        np.testing.assert_array_equal(batch.points[name].numpy(), base.points[name].numpy())
    pool = BatchSampler(d, GOAL, FixedData(data), config).pool.at(0)
    np.testing.assert_array_equal(steps.anchors.numpy(), pool.anchors[index].numpy())
    np.testing.assert_array_equal(batch.points["bellman"].numpy(), steps.anchors.numpy())


@pytest.mark.parametrize("all_pairs", [False, True])
def test_batch_sampler_draws_in_the_documented_order(domains, all_pairs):
    """Interior, boundary, a y per physics point (all pairs), data: the order seeds and
    checkpoints rely on."""
    d = domains["non_convex"]
    data = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 10, np.random.default_rng(0))
    if all_pairs:
        data = Dataset(data.points, data.distance, data.gradient,
                       np.tile(GOAL, (len(data), 1)))
    config = cg.TrainConfig(batch_interior=7, batch_boundary=5, batch_data=4,
                            all_pairs=all_pairs)
    sampler = BatchSampler(d, GOAL, FixedData(data), config)
    model = seeded_model(d.bounds, config)
    batch, steps = sampler.draw(model, 0, np.random.default_rng(9))
    assert steps is None  # no Bellman term: nothing drawn after the data batch
    rng = np.random.default_rng(9)
    x, (xb, nb) = d.sample_interior(7, rng), d.sample_boundary(5, rng)
    ys = [d.sample_interior(7, rng), d.sample_interior(5, rng)] if all_pairs else []
    expected = FixedData(data).batch(4, rng)
    assert list(batch.points) == ["interior", "boundary", "data"]
    for got, want in ((batch.points["interior"], x), (batch.points["boundary"], xb),
                      (batch.normals, nb), (batch.points["data"], expected.points),
                      (batch.data_distance, expected.distance)):
        np.testing.assert_array_equal(got.numpy(), want.astype(np.float32))
    if all_pairs:
        np.testing.assert_array_equal(batch.goals["interior"].numpy(), ys[0].astype(np.float32))
        np.testing.assert_array_equal(batch.goals["boundary"].numpy(), ys[1].astype(np.float32))
    else:
        assert all(g.shape == (2,) for g in batch.goals.values())
    assert batch.speed is None
