"""The descent selection keeps the training state whose validation descents do best (issue 42):
the field ends in that state, a resumed run makes the same checks and keeps the same state, and
it refuses to run without a validator."""

import numpy as np
import pytest
from robot_fixtures import CACHE_DIR, SMALL_RUN, robot_domain

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.config import TrainConfig
from cspace_geodesic.planning.descent_check import descent_validator, validation_starts
from cspace_geodesic.training.descent_selection import DescentSelection
from cspace_geodesic.training.robot import train_robot

CONFIG = TrainConfig(seed=0, min_iterations=400, max_iterations=400, weight_soner=100.0,
                     select_every=100, select_starts=30, checkpoint_every=200)


def _run(tmp_path=None, resume=False):
    domain = robot_domain("planar2")
    return train_robot(domain, SMALL_RUN, CONFIG, cache_dir=CACHE_DIR, progress=False,
                       checkpoint_dir=tmp_path, resume=resume,
                       validator=descent_validator(domain, domain.robot.goal, CONFIG))


def test_the_field_keeps_the_best_checked_state(tmp_path):
    """Checks at 100, 200, 300 and 400; the field's own validation success is the best of
    them, and the state kept is the later of equal best scores (at seed 0 the last is the best
    here: ``test_an_earlier_best_state_is_brought_back`` covers the other case)."""
    run = _run()
    scores = dict(run.result.selection)
    assert sorted(scores) == [100, 200, 300, 400]
    best = max(scores.values())
    kept = run.result.selected_iteration
    assert scores[kept] == best and kept == max(i for i, s in scores.items() if s == best)
    domain = robot_domain("planar2")
    again = descent_validator(domain, domain.robot.goal, CONFIG)(run.field.model)
    assert again == best


def test_a_resumed_run_makes_the_same_choice(tmp_path):
    """Interrupted after the checkpoint at 200 (the first run writes it, the second resumes
    from it): the same checks, the same kept state, the same weights."""
    first = _run(tmp_path)
    second = _run(tmp_path, resume=True)
    assert second.result.resumed_from == 200
    assert second.result.selection == first.result.selection
    assert second.result.selected_iteration == first.result.selected_iteration
    for k, v in first.field.model.state_dict().items():
        np.testing.assert_array_equal(v.numpy(), second.field.model.state_dict()[k].numpy())


def test_selection_needs_a_validator_and_sane_settings():
    domain = robot_domain("planar2")
    with pytest.raises(InputError, match="validator"):
        train_robot(domain, SMALL_RUN, CONFIG, cache_dir=CACHE_DIR, progress=False)
    with pytest.raises(InputError, match="select_every"):
        TrainConfig(select_every=-1)
    with pytest.raises(InputError, match="select_starts"):
        TrainConfig(select_starts=0)
    from cspace_geodesic.data.sources import FixedData
    from cspace_geodesic.domains.loading import load_domain
    from cspace_geodesic.training.trainer import train_field

    polygon = load_domain("non_convex")
    with pytest.raises(InputError, match="all_pairs"):
        train_field(polygon, np.array([-0.5, 0.5]), FixedData(None),
                    CONFIG.replace(all_pairs=True), progress=False, validator=lambda m: 0.0)
    with pytest.raises(InputError, match="count"):
        validation_starts(domain, 0, 0)


def test_ties_keep_the_later_state_and_the_score_leaves_training_alone():
    """Equal scores keep the later state; the validator runs in eval mode under a fork of
    torch's RNG (training's random draws after a check are those without it)."""
    import torch

    model = torch.nn.Linear(2, 1)
    seen = []

    def score(m):
        seen.append(m.training)
        torch.rand(5)  # a validator that draws from torch's generator
        return 0.5

    selection = DescentSelection(score, every=10)
    torch.manual_seed(0)
    selection.check(model, 10)
    with torch.no_grad():
        model.weight += 1.0
    selection.check(model, 20)
    after = torch.rand(1)
    torch.manual_seed(0)
    assert torch.equal(after, torch.rand(1))
    assert selection.best == (0.5, 20) and seen == [False, False] and model.training
    assert selection.finish(model, 20) == 20


def test_an_earlier_best_state_is_brought_back():
    """A later, worse check leaves the best state kept, and ``finish`` loads it back."""
    import torch

    model = torch.nn.Linear(2, 1)
    scores = iter([0.7, 0.5])
    selection = DescentSelection(lambda m: next(scores), every=10)
    selection.check(model, 10)
    best = {k: v.clone() for k, v in model.state_dict().items()}
    with torch.no_grad():
        model.weight += 1.0
    assert selection.finish(model, 20) == 10
    assert selection.scores == [(10, 0.7), (20, 0.5)]
    for k, v in model.state_dict().items():
        assert torch.equal(v, best[k])


def test_patience_counts_checks_since_the_best():
    """``exhausted`` after ``patience`` checks in a row without a new best; a tie is a new
    best (the later state is kept), so it starts the count again; 0 never stops."""
    import torch

    model = torch.nn.Linear(2, 1)
    for patience, scores, stops_after in ((2, [0.5, 0.4, 0.5, 0.3, 0.2, 0.9], 5),
                                          (1, [0.2, 0.1], 2), (0, [0.9, 0.1, 0.1, 0.1], None)):
        given = iter(scores)
        selection = DescentSelection(lambda m, s=given: next(s), every=10, patience=patience)
        stopped = None
        for k in range(len(scores)):
            selection.check(model, 10 * (k + 1))
            if selection.exhausted():
                stopped = k + 1
                break
        assert stopped == stops_after, (patience, scores)


def test_training_stops_when_the_checks_stop_improving():
    """With ``select_patience`` the run ends at the check that exhausted it (without it the
    same run goes to its 400: ``test_the_field_keeps_the_best_checked_state``), keeps the best
    state and says where it stopped."""
    scores = iter([0.6, 0.4, 0.5, 0.7, 0.8])  # checks at 100, 200, 300 (stop: 2 since 100)
    config = CONFIG.replace(select_patience=2)
    domain = robot_domain("planar2")
    seen = []

    def validator(model):
        seen.append(1)
        return next(scores)

    run = train_robot(domain, SMALL_RUN, config, cache_dir=CACHE_DIR, progress=False,
                      validator=validator)
    assert run.result.selection_stop == 300 and run.result.iterations == 300
    assert run.result.selected_iteration == 100
    assert [it for it, _ in run.result.selection] == [100, 200, 300] and len(seen) == 3
