"""The planar motion figure has a fixed grid (no constrained layout, for the speed of
`servoctc run`): on the built-in planar scenarios every text lies inside the figure and
no label of the right-hand panels reaches into panel (a)."""

from __future__ import annotations

import pytest

from servoctc.scenario.files import builtin_scenario


@pytest.mark.parametrize("name", ["paper", "paper_bounded", "crane_winch", "two_mass_nmp"])
def test_planar_motion_figure_texts_fit(name):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    res = builtin_scenario(name, t_final=None).run()
    fig = res.plot("motion")
    assert fig.get_layout_engine() is None  # the fixed grid
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    r = canvas.get_renderer()
    tight = fig.get_tightbbox(r)  # every artist drawn, inches
    w, h = fig.get_size_inches()
    assert tight.x0 >= 0 and tight.y0 >= 0 and tight.x1 <= w and tight.y1 <= h, tight
    assert tight.width > 0.97 * w and tight.height > 0.95 * h  # and the page is used
    ax_a, *right = fig.axes
    a_right = ax_a.get_window_extent(r).x1
    for ax in right:  # the y labels and tick labels of (b)-(d) stay right of panel (a)
        assert ax.yaxis.get_tightbbox(r).x0 > a_right, ax.get_title()
    titles = [ax.title.get_window_extent(r) for ax in fig.axes]
    sup = fig._suptitle.get_window_extent(r)
    assert all(sup.y0 > tb.y1 for tb in titles)  # the suptitle above every panel title
