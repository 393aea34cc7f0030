import numpy as np
import pytest

from codescape.tasks import DesignSpace


def make():
    return DesignSpace([0.0, -2.0, 10.0], [1.0, 2.0, 30.0], [True, False, True], names=["a", "b", "c"])


def test_attributes():
    s = make()
    assert s.dim == 3
    assert s.names == ("a", "b", "c")
    np.testing.assert_array_equal(s.morphology, [True, False, True])
    np.testing.assert_array_equal(s.control, [False, True, False])
    assert (s.n_morphology, s.n_control) == (2, 1)


def test_round_trip(rng):
    s = make()
    x = rng.uniform(-1, 1, (50, 3))
    p = np.asarray(s.to_physical(x))
    assert np.all(p >= s.lower - 1e-6) and np.all(p <= s.upper + 1e-6)
    np.testing.assert_allclose(np.asarray(s.from_physical(p)), x, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s.to_physical(-np.ones(3))), s.lower, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(s.to_physical(np.ones(3))), s.upper, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(s.to_physical(np.zeros(3))), (s.lower + s.upper) / 2, rtol=1e-6)


def test_round_trip_float64(x64, rng):
    s = make()
    x = rng.uniform(-1, 1, (50, 3))
    np.testing.assert_allclose(np.asarray(s.from_physical(s.to_physical(x))), x, atol=1e-14)


@pytest.mark.parametrize(
    "args, msg",
    [
        (([0, 0], [1], [True, True]), "shape"),
        (([0, 1], [1, 1], [True, True]), "upper must exceed lower"),
        (([0, np.nan], [1, 1], [True, True]), "finite"),
    ],
)
def test_bad_spaces(args, msg):
    with pytest.raises(ValueError, match=msg):
        DesignSpace(*args)


def test_check():
    s = make()
    s.check([0.0, 0.5, -1.0])
    with pytest.raises(ValueError, match="shape"):
        s.check([0.0, 0.5])
    with pytest.raises(ValueError, match="NaN"):
        s.check([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="outside"):
        s.check([0.0, 1.5, 0.0])
    with pytest.raises(ValueError, match=r"\(B, 3\)"):
        s.check(np.zeros(3), batched=True)
