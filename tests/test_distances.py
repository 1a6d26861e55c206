import numpy as np
import pytest

from placebench.adapters.distances import squared_euclidean


def test_squared_euclidean_is_the_sum_of_squared_differences():
    db = np.array([[0.0, 0.0], [3.0, 4.0], [1.0, 1.0]])
    query = np.array([[0.0, 0.0], [1.0, 2.0]])
    # by hand: (0,0)-(0,0)=0, (0,0)-(1,2)=1+4=5, (3,4)-(0,0)=25, (3,4)-(1,2)=4+4=8, (1,1)-(0,0)=2, (1,1)-(1,2)=1
    expected = np.array([[0, 5], [25, 8], [2, 1]], np.float32)
    found = squared_euclidean(db, query)
    assert found.dtype == np.float32 and found.shape == (3, 2)
    np.testing.assert_allclose(found, expected, atol=1e-5)


def test_squared_euclidean_of_a_row_with_itself_is_not_negative():
    rng = np.random.default_rng(0)
    rows = rng.normal(size=(50, 128)).astype(np.float32) * 1e3
    assert (squared_euclidean(rows, rows) >= 0).all()


def test_squared_euclidean_refuses_blocks_of_different_dimension():
    with pytest.raises(ValueError, match="same D"):
        squared_euclidean(np.zeros((2, 3)), np.zeros((2, 4)))
