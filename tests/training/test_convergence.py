"""The stopping rules: the paper's (total loss settled) and the fit-aware default (every term
settled and the data fit; an unfit plateau is escaped, not called converged)."""

import numpy as np
import pytest
import torch

import cspace_geodesic as cg
from cspace_geodesic.data.sources import FixedData
from cspace_geodesic.field.data_fit import DataFit
from cspace_geodesic.training.convergence import (
    MAX_DATA_SCALE,
    BestFit,
    ConvergenceRule,
    FitAwareRule,
    PlateauEscape,
    Verdict,
)

GOAL = np.array([-0.5, 0.5])


def fit(rel: float) -> DataFit:
    return DataFit(tuples=10, mean_distance=rel, max_distance=rel, mean_relative=rel,
                   mean_angle_deg=0.0, max_angle_deg=0.0, label_mean=1.0)


def test_paper_rule():
    rule = ConvergenceRule(min_iterations=300, window=100, tolerance=1e-4)
    verdicts = [rule.add(1.0) for _ in range(300)]
    assert all(v is Verdict.CONTINUE for v in verdicts[:299]) and verdicts[299] is Verdict.STOP
    assert rule.paper_stop == 300  # flat loss: stops at the minimum
    rule = ConvergenceRule(min_iterations=10, window=100, tolerance=1e-4)
    assert all(rule.add(1.0 - 1e-5 * i) is Verdict.CONTINUE for i in range(400))  # 1e-3/window


def rule_with(terms: dict[str, list[float]], fits: list[float] | None, limit: float = 0.02,
              min_iterations: int = 200) -> tuple[FitAwareRule, list[int]]:
    asked: list[int] = []

    def measure() -> DataFit:
        asked.append(1)
        return fit(fits[min(len(asked), len(fits)) - 1])
    return FitAwareRule(min_iterations, 100, 1e-4, lambda: terms,
                        None if fits is None else measure, limit), asked


def feed(rule: FitAwareRule, terms: dict[str, list[float]], n: int,
         term_values: dict[str, float]) -> list[Verdict]:
    out = []
    for _ in range(n):
        for k, v in term_values.items():
            terms[k].append(v)
        out.append(rule.add(sum(term_values.values())))
    return out


def test_an_unfit_plateau_is_escaped_and_the_count_starts_again():
    terms = {"eikonal": [], "data": []}
    rule, asked = rule_with(terms, fits=[0.3, 0.01])
    verdicts = feed(rule, terms, 400, {"eikonal": 0.1, "data": 0.5})
    # settled at 200: the fit (0.3 > 0.02) sends it on; two windows later the second fit passes
    assert verdicts[199] is Verdict.ESCAPE and rule.escapes == [200]
    assert all(v is Verdict.CONTINUE for v in verdicts[200:399]) and verdicts[399] is Verdict.STOP
    assert len(asked) == 2 and rule.paper_stop == 200


def test_without_a_fit_settling_is_enough_and_every_term_must_settle():
    terms = {"eikonal": [], "data": []}
    rule, _ = rule_with(terms, fits=None)
    assert feed(rule, terms, 200, {"eikonal": 0.1, "data": 0.5})[-1] is Verdict.STOP
    # the total is flat but the two terms drift apart by 1e-3 a window: not settled
    terms = {"eikonal": [], "data": []}
    rule, _ = rule_with(terms, fits=None)
    for i in range(600):
        terms["eikonal"].append(0.1 + 1e-5 * i)
        terms["data"].append(0.5 - 1e-5 * i)
        assert rule.add(0.6) is Verdict.CONTINUE
    assert rule.paper_stop == 200  # where the paper's rule (the total alone) would have stopped


def test_truncation_forgets_the_escapes_and_the_paper_stop_it_undoes():
    terms = {"data": []}
    rule, _ = rule_with(terms, fits=[0.5])
    feed(rule, terms, 250, {"data": 0.5})
    assert rule.escapes == [200] and rule.paper_stop == 200
    rule.truncate(150)
    del terms["data"][150:]
    assert rule.escapes == [] and rule.paper_stop is None and len(rule.losses) == 150


def test_escapes_raise_the_data_weight_up_to_a_cap():
    w = PlateauEscape(4.0)
    assert [w.data_scale(k) for k in range(3)] == [1.0, 4.0, 16.0]
    assert w.data_scale(20) == MAX_DATA_SCALE


def test_a_collapsed_fit_brings_back_the_best_weights_with_half_the_learning_rate():
    model = torch.nn.Linear(1, 1)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    fits = iter([0.30, 0.10, 0.14, 0.40])  # better, better, worse (< 1.5x), collapsed (4x)
    best = BestFit(lambda: fit(next(fits)), model, opt, 1e-5)
    assert not best.check(100)
    with torch.no_grad():
        model.weight.fill_(2.0)
    assert not best.check(200) and best.best == 0.10  # the state with weight 2 is kept
    with torch.no_grad():
        model.weight.fill_(-7.0)
    assert not best.check(300)  # 0.14 is within the collapse factor: no restore
    assert best.check(400) and best.restores == [400]
    assert model.weight.item() == 2.0
    assert opt.param_groups[0]["lr"] == pytest.approx(5e-4)


def quick(**changes) -> cg.TrainConfig:
    return cg.TrainConfig(**{"seed": 0, "min_iterations": 60, "max_iterations": 300,
                             "window": 20, "tolerance": 0.05, **changes})


def test_training_does_not_call_an_unfit_field_converged(domains):
    """On the non-convex domain after a few hundred iterations the 30 exact tuples are fit to
    a few percent at best: with a fit tolerance of 0 the fit rule never converges and escapes
    every two windows once settled; with an unreachable tolerance it converges where the paper's
    rule does. Breaking the fit check (``FitAwareRule`` stopping on settling alone) fails the
    first half."""
    d = domains["non_convex"]
    data = FixedData(cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 30,
                                       np.random.default_rng(0)))
    _, strict = cg.train_field(d, GOAL, data, quick(fit_tolerance=0.0), progress=False)
    assert not strict.converged and strict.iterations == 300
    assert strict.paper_stop is not None and len(strict.escapes) >= 2
    assert strict.escapes[0] >= strict.paper_stop
    _, loose = cg.train_field(d, GOAL, data, quick(fit_tolerance=100.0), progress=False)
    _, paper = cg.train_field(d, GOAL, data, quick(convergence="paper"), progress=False)
    assert paper.converged and paper.iterations == paper.paper_stop
    assert loose.converged and loose.escapes == () and loose.iterations >= paper.iterations
    assert strict.losses[:paper.iterations] == paper.losses  # the same steps up to the stop


def test_the_data_weight_escape_fits_the_data_better(domains):
    """The escape multiplies the data term: after the same 600 iterations, the data residual is
    well below that of a run trained at the plain weight throughout. With the escape's scale
    ignored in the loop the two runs are the same and this fails."""
    from cspace_geodesic.field.data_fit import model_fit

    d = domains["non_convex"]
    labels = cg.sample_dataset(d, cg.ExactPolygonReference(d, GOAL), 30,
                               np.random.default_rng(0))
    plain, _ = cg.train_field(d, GOAL, FixedData(labels),
                              quick(convergence="paper", min_iterations=600, max_iterations=600),
                              progress=False)
    escaped, result = cg.train_field(d, GOAL, FixedData(labels),
                                     quick(fit_tolerance=0.0, max_iterations=600),
                                     progress=False)
    assert result.escapes and result.iterations == 600
    before = model_fit(plain.model, labels, GOAL).mean_relative
    after = model_fit(escaped.model, labels, GOAL).mean_relative
    assert after < 0.5 * before, (before, after)


def test_bad_rule_settings_are_refused():
    for changes, message in (({"convergence": "never"}, "convergence"),
                             ({"fit_tolerance": -1.0}, "fit_tolerance"),
                             ({"escape_factor": 1.0}, "escape_factor")):
        with pytest.raises(cg.InputError, match=message):
            cg.TrainConfig(**changes)
