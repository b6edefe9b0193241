"""The toolkit's exceptions survive pickling, so a Dask or process-pool worker can raise them."""
import pickle

import pytest

from sensorplan.models.errors import (CheckFailed, InputError, Interrupted, RowsFailed, SolverError,
                                      SolverInterrupted)

EXAMPLES = [
    InputError("horizon", "must be a positive integer, got -3"),
    SolverError("ipopt", "Infeasible_Problem_Detected", "step 4"),
    SolverError("bonmin", "LIMIT_EXCEEDED"),
    CheckFailed("potential gradient differs from AD by 1e-3"),
    RowsFailed({"rows": 3}, ["demo {'N': 5} 0: boom"]),
    Interrupted("interrupted: 3 rows stored in out/"),
    SolverInterrupted("ipopt", "User_Requested_Stop"),
]


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_exception_round_trips_through_pickle(error):
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error)
    assert str(copy) == str(error)
    assert vars(copy) == vars(error)
