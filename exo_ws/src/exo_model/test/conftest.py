import csv

import numpy as np
import pytest

from exo_model import params


def _read_gait_csv(leg):
    """The shipped Fukuchi CSV of one leg, read here independently of exo_model.gait."""
    with open(params.data_path(f"fukuchi2018_WBDS01_T03_0p85ms_{leg}.csv")) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="session")
def gait_csv():
    return _read_gait_csv
