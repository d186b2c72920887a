"""The data-set loaders: shapes, columns and the CPU estimate switch."""

import numpy as np
import pytest

from npml.datasets import (
    load_auto_mpg,
    load_boston,
    load_concrete,
    load_cpu_performance,
    make_wam_kinematics,
)


def test_cpu_performance_with_and_without_the_published_estimate():
    honest = load_cpu_performance()
    leaky = load_cpu_performance(include_estimate=True)
    assert honest.data.shape == (209, 6)
    assert leaky.data.shape == (209, 7)
    assert honest.feature_names == ["syct", "mmin", "mmax", "cach", "chmin", "chmax"]
    assert leaky.feature_names == [*honest.feature_names, "estperf"]
    np.testing.assert_array_equal(leaky.data[:, :6], honest.data)
    np.testing.assert_array_equal(leaky.target, honest.target)
    # estperf is a model of the target: far closer to it than the target's own spread.
    resid = leaky.target - leaky.data[:, 6]
    assert resid.std() < 0.3 * leaky.target.std()
    assert "leaks" in leaky.source
    with pytest.raises(ValueError, match="include_estimate"):
        load_cpu_performance(include_estimate="yes")


@pytest.mark.parametrize(
    ("loader", "shape"),
    [(load_boston, (506, 13)), (load_concrete, (1030, 8)), (load_auto_mpg, (392, 7))],
)
def test_real_sets_have_the_documented_shapes(loader, shape):
    d = loader()
    assert d.data.shape == shape and d.target.shape == (shape[0],)
    assert np.all(np.isfinite(d.data)) and np.all(np.isfinite(d.target))


def test_wam_kinematics_is_reproducible_and_inside_the_joint_ranges():
    a = make_wam_kinematics(200, random_state=3)
    b = make_wam_kinematics(200, random_state=3)
    np.testing.assert_array_equal(a.data, b.data)
    assert a.data.shape == (200, 4) and a.target.shape == (200, 3)
    # Reach of the arm: shoulder to wrist 0.55 + 0.30 m plus the offsets, in mm.
    assert np.all(np.linalg.norm(a.target, axis=1) < 1000)
