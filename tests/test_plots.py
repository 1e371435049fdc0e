import matplotlib
import numpy as np
import pytest

from dpct import plots
from dpct.cli import main

from conftest import EXAMPLES

matplotlib.use("Agg")

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name", plots.FIGURES)
def test_every_figure_has_units_and_a_legend(paper_plans, name):
    fig = getattr(plots, name)(paper_plans["case2"])
    for ax in fig.axes:
        assert ("[" in ax.get_ylabel() and "]" in ax.get_ylabel()) or "=" in ax.get_ylabel()
        assert ax.get_xlabel() == "" or "[" in ax.get_xlabel() or "r" in ax.get_xlabel()
        assert ax.get_legend() is not None
    assert fig.axes[0].get_title()


def test_position_figure_shows_the_part_on_the_belt(paper_plans):
    result = paper_plans["case1"]
    fig = plots.position(result)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    t, part = lines["part"].get_data()
    # The part moves at the belt's 0.2 m/s and starts 0.1 m behind the hand.
    assert np.allclose(np.diff(part) / np.diff(t), 0.2)
    assert part[0] == pytest.approx(-0.1)
    settle = [
        line for line in fig.axes[0].get_lines() if line.get_xdata()[0] == line.get_xdata()[-1]
    ]
    assert settle and settle[0].get_xdata()[0] == pytest.approx(result.settling_time)


def test_torque_figure_draws_the_limits(paper_plans):
    fig = plots.torques(paper_plans["case1"])
    levels = sorted(
        {round(line.get_ydata()[0], 9) for ax in fig.axes for line in ax.get_lines()
         if len(set(line.get_ydata())) == 1 and line.get_linestyle() == "--"}
    )  # fmt: skip
    assert levels == [-0.5, -0.2, 0.2, 0.5]


def test_phase_plane_draws_the_dp_path(paper_plans):
    result = paper_plans["case1"]
    fig = plots.phase_plane(result)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    x, y = lines["DP path nodes"].get_data()
    np.testing.assert_allclose(x, result.grid.x1)
    assert y[0] == 0.0 and y[-1] == pytest.approx(result.scenario.part_speed)


def test_trajectory_alone_can_be_plotted(paper_plans):
    fig = plots.velocity(paper_plans["case1"].trajectory)
    assert len(fig.axes[0].get_lines()) == 2


def test_plan_cli_writes_the_figures(tmp_path):
    assert main(["plan", str(EXAMPLES / "paper_case1.toml"), "--plots", str(tmp_path)]) == 0
    for name in plots.FIGURES:
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG


def test_comparison_figures(paper_plans, tmp_path):
    written = plots.save_comparison(paper_plans, tmp_path)
    assert len(written) == len(plots.COMPARISONS)
    assert all(path.read_bytes()[:8] == PNG for path in written)
