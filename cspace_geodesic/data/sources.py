"""Where the data loss gets its batch each iteration: a fixed dataset, or fresh exact samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cspace_geodesic.data.dataset import Dataset, Reference, sample_dataset
from cspace_geodesic.domains.base import Domain


class DataSource:
    """Yields one data batch per iteration (or None when there is no data)."""

    def batch(self, size: int, rng: np.random.Generator) -> Dataset | None:
        raise NotImplementedError


@dataclass
class FixedData(DataSource):
    """A fixed dataset: the whole set when smaller than the batch, else a random subset."""

    data: Dataset

    def batch(self, size: int, rng: np.random.Generator) -> Dataset | None:
        n = len(self.data)
        if n == 0:
            return None
        if n <= size:
            return self.data
        idx = rng.choice(n, size=size, replace=False)
        return self.data.subset(idx)


@dataclass
class FreshExactData(DataSource):
    """The paper's infinite-data mode: new uniform points, exactly labelled, every iteration."""

    domain: Domain
    reference: Reference

    def batch(self, size: int, rng: np.random.Generator) -> Dataset | None:
        return sample_dataset(self.domain, self.reference, size, rng)
