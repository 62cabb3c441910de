"""Checks on figures that several experiments' tests share."""


def assert_one_legend_outside_the_axes(fig) -> list[str]:
    """The figure has one legend, below or beside every axes so that it covers no data; its labels."""
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    box = fig.legends[0].get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in fig.axes)
    return [t.get_text() for t in fig.legends[0].get_texts()]


def texts(fig) -> list:
    """Every text the figure shows: titles, axis and tick labels, annotations, legends."""
    from matplotlib.text import Text

    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    shown = []
    for text in fig.findobj(Text):
        if not text.get_visible() or not text.get_text().strip():
            continue
        box = text.get_window_extent(renderer)
        if box.width > 0 and box.height > 0 and fig.bbox.overlaps(box):
            shown.append(text)
    return shown


def tick_labels(ax) -> list:
    """The tick labels drawn on ``ax`` (and its secondary axes): those within the view limits."""
    axes = [ax, *ax.child_axes]
    found = []
    for each in axes:
        for axis in (each.xaxis, each.yaxis):
            low, high = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks():
                if tick.label1.get_text().strip() and low <= tick.get_loc() <= high:
                    found.append(tick.label1)
                if tick.label2.get_visible() and tick.label2.get_text().strip() and low <= tick.get_loc() <= high:
                    found.append(tick.label2)
    return found


def assert_texts_apart(fig) -> None:
    """No two texts of the figure overlap, and no axis label, tick label or title lies on another axes."""
    from matplotlib.text import Text

    renderer = fig.canvas.get_renderer()
    fig.canvas.draw()
    shown = [t for t in texts(fig) if not any(t in legend.get_texts() for legend in fig.legends)]
    drawn = {id(t) for ax in fig.axes for t in tick_labels(ax)}
    ticks = {
        id(t)
        for ax in fig.axes
        for each in (ax, *ax.child_axes)
        for t in each.get_xticklabels() + each.get_yticklabels()
    }
    shown = [t for t in shown if id(t) in drawn or id(t) not in ticks]  # tick labels outside the view are not drawn
    boxes = [(t, t.get_window_extent(renderer)) for t in shown]
    clashes = [
        (a.get_text(), b.get_text())
        for i, (a, box) in enumerate(boxes)
        for b, other in boxes[i + 1 :]
        if box.overlaps(other)
    ]
    assert clashes == [], clashes
    for ax in fig.axes:
        own = {ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label, *tick_labels(ax)}
        for other in fig.axes:
            if other is ax:
                continue
            area = other.get_window_extent(renderer)
            on = [
                t.get_text()
                for t in own
                if isinstance(t, Text) and t.get_text().strip() and t.get_window_extent(renderer).overlaps(area)
            ]
            assert on == [], (on, other.get_title())


def assert_texts_clear_of_lines(ax, lines) -> None:
    """No text of ``ax`` (annotations, tick labels of its secondary axes) covers a point of ``lines``,
    their segments sampled finely in display space."""
    import numpy as np

    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    points = []
    for line in lines:
        xy = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        xy = xy[np.isfinite(xy).all(axis=1)]
        for a, b in zip(xy[:-1], xy[1:]) if line.get_linestyle() not in ("None", "", " ") else []:
            points.extend(a + (b - a) * t for t in np.linspace(0, 1, 50))
        points.extend(xy)
    labels = list(ax.texts) + [t for child in ax.child_axes for t in tick_labels(child)]
    for text in labels:
        box = text.get_window_extent(renderer)
        covered = [p for p in points if box.x0 <= p[0] <= box.x1 and box.y0 <= p[1] <= box.y1]
        assert covered == [], (text.get_text(), len(covered))
