"""ddpc_common.ordered.matmul: the products of the loop, in numpy's own loops instead of the CPU's BLAS kernel."""

import numpy as np
import pytest

from ddpc_common.ordered import matmul


@pytest.mark.parametrize("shapes", [((7,), (7,)), ((7,), (7, 3)), ((4, 7), (7,)), ((4, 7), (7, 3)),
                                    ((5, 4, 7), (7, 3))])
def test_matmul_is_the_matrix_product(shapes):
    rng = np.random.default_rng(len(shapes[0]) + 10 * len(shapes[1]))
    a, b = rng.standard_normal(shapes[0]), rng.standard_normal(shapes[1])
    expected = a @ b
    product = matmul(a, b)
    assert np.shape(product) == np.shape(expected)
    assert np.allclose(product, expected, rtol=1e-14, atol=1e-14)


def test_matmul_by_hand():
    assert matmul([[1.0, 2.0], [3.0, 4.0]], [5.0, 6.0]).tolist() == [17.0, 39.0]
    assert float(matmul([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])) == 32.0


def test_matmul_sums_in_one_order_whatever_the_operands_memory_layout():
    """The same numbers give the same bits, transposed copy or view: no path through another kernel."""
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((38, 60)), rng.standard_normal((60, 38))
    assert np.array_equal(matmul(a, b), matmul(np.asfortranarray(a), np.ascontiguousarray(b)))
    assert np.array_equal(matmul(a.T.copy().T, b), matmul(a, b))


def test_matmul_names_unsupported_operands():
    with pytest.raises(ValueError, match="3 and 3 dimensions: valid are 1-d or 2-d"):
        matmul(np.zeros((2, 2, 2)), np.zeros((2, 2, 2)))
