"""The paper's figures as a reader looks at them: the legend off the data, every direction
told apart where two coincide (Example (b)'s A1 and A4 in Figure 7), axes that say their
units."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from station.planning.figures import PAPER_FIGURES, plot_controls, plot_gamma


def _figure(number: int):
    _, build, kind = PAPER_FIGURES[number]
    fig, ax = plt.subplots()
    (plot_controls if kind == "controls" else plot_gamma)(build(), ax)
    return fig, ax


def test_figure_7_tells_a1_from_a4_and_says_the_units() -> None:
    fig, ax = _figure(7)
    lines = ax.get_lines()
    labels = [line.get_label() for line in lines]
    assert labels == [
        "$\\epsilon u_1$ along A1 (rad/s)",
        "$\\epsilon u_2$ along A2 (rad/s)",
        "$\\epsilon u_3$ along A4 (m/s)",
    ]
    a1, _, a4 = lines
    assert (a1.get_linestyle(), a1.get_linewidth()) != (a4.get_linestyle(), a4.get_linewidth())
    assert a4.get_linewidth() < a1.get_linewidth()  # drawn after it, thinner: both show
    assert ax.get_xlabel() == "time t (s)" and "body rate" in ax.get_ylabel()
    plt.close(fig)


def test_every_figure_keeps_its_legend_off_the_data() -> None:
    for number in PAPER_FIGURES:
        fig, ax = _figure(number)
        legend = ax.get_legend()
        fig.canvas.draw()
        box = legend.get_window_extent()
        axes_box = ax.get_window_extent()
        assert box.x0 >= axes_box.x1, number  # beside the axes, not over the curves
        plt.close(fig)


def test_gamma_figures_name_their_units() -> None:
    fig, ax = _figure(4)
    labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert labels[:6] == [f"$\\gamma_{i}$ ({u})" for i, u in
                          zip(range(1, 7), ["rad"] * 3 + ["m"] * 3, strict=True)]  # fmt: skip
    assert "targets" in ax.get_ylabel()
    plt.close(fig)
