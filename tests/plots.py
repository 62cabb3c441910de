"""Checks on figures that several experiments' tests share."""


def assert_one_legend_outside_the_axes(fig) -> list[str]:
    """The figure has one legend, below or beside every axes so that it covers no data; its labels."""
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    box = fig.legends[0].get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    return [t.get_text() for t in fig.legends[0].get_texts()]
