"""The confusion-matrix image: every cell written out, labels on both axes."""

import pytest
from PIL import Image

from ampkit.errors import ConfigError
from ampkit.eval.matrix_plot import matrix_figure, save_matrix_image


def test_cells_and_labels():
    m = [[0.86, 0.14, None], [0.05, 0.95, 0.0], [0.0, 0.25, 0.75]]
    fig = matrix_figure(m, ["walk", "run", "jump"], ["walk", "run", "jump"], "confusion")
    ax = fig.axes[0]
    cells = [t.get_text() for t in ax.texts]
    assert cells == ["0.86", "0.14", "-", "0.05", "0.95", "0.00", "0.00", "0.25", "0.75"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["walk", "run", "jump"]
    assert ax.get_ylabel() == "commanded" and ax.get_title() == "confusion"
    # the darkest cells (above 0.6 of the largest) are written in white
    colours = [t.get_color() for t in ax.texts]
    assert colours[0] == "white" and colours[1] == "black"


def test_a_wide_matrix_keeps_rows_as_rows_and_columns_as_columns():
    # 2 commanded rows x 3 recognised columns, different labels: cell m[i][j] sits at x = j, y = i
    m = [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]
    ax = matrix_figure(m, ["a", "b"], ["x", "y", "z"], "t").axes[0]
    assert ax.images[0].get_array().shape == (2, 3)
    at = {t.get_text(): t.get_position() for t in ax.texts}
    assert at["0.20"] == (1, 0) and at["0.40"] == (0, 1) and at["0.60"] == (2, 1)
    assert [t.get_text() for t in ax.get_yticklabels()] == ["a", "b"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["x", "y", "z"]


def test_saved_image_and_shape_error(tmp_path):
    path = save_matrix_image(tmp_path / "c.png", [[1.0, 0.0], [0.5, 0.5]], ["a", "b"], ["a", "b"], "t")
    with Image.open(path) as im:
        assert im.size == (int(100 * (1.2 + 2.2)), int(100 * (1.0 + 1.8)))  # figsize x dpi
    with pytest.raises(ConfigError, match=r"shape \(2, 2\) for 3 row"):
        matrix_figure([[1.0, 0.0], [0.5, 0.5]], ["a", "b", "c"], ["a", "b"], "t")
