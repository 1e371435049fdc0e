import matplotlib
import numpy as np
import pytest

from dpct.cli import main
from dpct.output import plots

from conftest import EXAMPLES

matplotlib.use("Agg")

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name", plots.FIGURES)
def test_every_figure_has_units_and_a_legend(paper_plans, name):
    fig = getattr(plots, name)(paper_plans["case2"])
    for ax in fig.axes:
        assert ("[" in ax.get_ylabel() and "]" in ax.get_ylabel()) or "=" in ax.get_ylabel()
        # time with its unit, or the path parameter (unitless); shared x axes show one label
        assert ax.get_xlabel() in ("", "time from t0 [s]", "x1 = r (path parameter)")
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


def _fake_sweep():
    """A 4 x 3 x 2 sweep whose rows are made by hand, no planning. At torque_scale = 1 there
    is one point per map letter; at torque_scale = 2 every point settles after 0.5 s."""
    from dpct.model.scenario import Scenario
    from dpct.sweeps.run import SweepResult, columns
    from dpct.sweeps.spec import SweepSpec

    base = Scenario.from_toml(EXAMPLES / "paper_case2.toml")
    spec = SweepSpec(base, {"belt_speed": [0.1, 0.2, 0.3, 0.4], "part_offset": [0.05, 0.1, 0.2],
                            "torque_scale": [1.0, 2.0]})  # fmt: skip
    outcomes = [
        ("ok", "", 0.83), ("ok", "", None),
        ("infeasible", "joint1 torque; joint2 acceleration", None),
        ("infeasible", "joint2 velocity; jerk; torque_rate", None), ("infeasible", "window", None),
        ("infeasible", "joint1 position", None), ("infeasible", "reach", None),
        ("infeasible", "singular", None), ("infeasible", "ik", None),
        ("infeasible", "", None), ("invalid", "", None), ("error", "", None),
    ]  # fmt: skip
    rows = []
    for index, values in spec.points():
        status, blocking, settling = outcomes[index // 2] if index % 2 == 0 else ("ok", "", 0.5)
        row = dict.fromkeys(columns(spec)) | values
        row |= {"point": index, "status": status, "blocking": blocking, "error": ""}
        row |= {"settling_time": settling, "cost": 1.0 if status == "ok" else None}
        rows.append(row)
    return SweepResult(spec, columns(spec), tuple(rows), (), 0.0, "by hand")


#: The letters of the fake sweep's map at torque_scale = 1, by (belt speed, part offset)
#: index: point 2 i is (i // 3, i % 3), the first axis varies slowest.
LETTERS = {
    (0, 0): "0.83", (0, 1): "–", (0, 2): "TA", (1, 0): "VJQ", (1, 1): "W", (1, 2): "P",
    (2, 0): "R", (2, 1): "S", (2, 2): "K", (3, 0): "?", (3, 1): "I", (3, 2): "E",
}  # fmt: skip


def _texts(fig) -> dict:
    return {(round(t.get_position()[0]), round(t.get_position()[1])): t.get_text()
            for t in fig.axes[0].texts}  # fmt: skip


@pytest.mark.parametrize("quantity", plots.SWEEP_MAPS)
def test_sweep_map_marks_each_point_with_its_letter(quantity):
    import matplotlib.pyplot as plt

    fig = plots.sweep_map(_fake_sweep(), quantity)  # x, y: the first two axes
    try:
        expected = dict(LETTERS)
        if quantity == "cost":
            expected[(0, 0)] = "1"  # the cost of the one settled point
        elif quantity == "feasibility":
            del expected[(0, 0)]  # a planned point is only a colour
        assert _texts(fig) == expected
        legend = sorted(t.get_text() for t in fig.legends[0].get_texts())
        described = [f"{c}  {text}" for c, text in plots.SWEEP_LETTERS.items()]
        assert legend == sorted(described + (["planned"] if quantity == "feasibility" else []))
        assert "at torque_scale = 1" in fig.axes[0].get_title()
    finally:
        plt.close(fig)


def test_sweep_map_checks_its_axes_and_at():
    import matplotlib.pyplot as plt

    from dpct.sweeps.spec import SweepSpec

    result = _fake_sweep()
    with pytest.raises(ValueError, match="the sweep has no axis 'speed'"):
        plots.sweep_map(result, x="speed")
    with pytest.raises(ValueError, match="at: the sweep has no axis 'n1'"):
        plots.sweep_map(result, at={"n1": 20})
    with pytest.raises(ValueError, match="at: the axis 'part_offset' runs along the map"):
        plots.sweep_map(result, at={"part_offset": 0.1})
    with pytest.raises(ValueError, match=r"at: 3 is not a value of the axis 'torque_scale'; its"):
        plots.sweep_map(result, at={"torque_scale": 3})
    fig = plots.sweep_map(result, "settling_time", at={"torque_scale": 2})
    assert set(_texts(fig)) == set(LETTERS) and set(_texts(fig).values()) == {"0.50"}
    assert "at torque_scale = 2" in fig.axes[0].get_title()
    plt.close(fig)
    one = SweepSpec(result.spec.base, {"belt_speed": [0.1, 0.2]})
    assert plots.sweep_axes(one) == plots.sweep_axes(one, x="belt_speed") == ("belt_speed", None)
    with pytest.raises(ValueError, match="the sweep's only axis, 'belt_speed', is the map's y"):
        plots.sweep_axes(one, y="belt_speed")


def test_tracking_figure_has_units_legends_and_the_replans():
    """dpct track's figure: part and hand along the line [mm], the error [mm], time [s], and
    one marker line per re-plan."""
    import dpct
    from dpct.simulation.tracking import track

    run = track(dpct.Scenario.from_toml(EXAMPLES / "paper_case1_belt_stop.toml"), encoder_rate=50.0)
    fig = plots.tracking(run)
    top, bottom = fig.axes
    assert top.get_ylabel() == "along the line [mm]" and "[mm]" in bottom.get_ylabel()
    assert bottom.get_xlabel() == "t [s]" and top.get_legend() and bottom.get_legend()
    marked = [line for line in bottom.get_lines() if line.get_xdata()[0] == line.get_xdata()[-1]]
    assert len(marked) >= len(run.replans)


def test_a_prismatic_joint_is_plotted_in_newtons_and_metres(tmp_path):
    """The slider's only joint is prismatic: its force in N, its speed in m/s."""
    import dpct
    from test_planner import slider_scenario

    plan = dpct.plan(slider_scenario(tmp_path, speed=0.5, check="nodes"))
    assert plots.torques(plan).axes[0].get_ylabel().endswith("[N]")
    assert plots.joint_velocities(plan).axes[0].get_ylabel().endswith("[m/s]")
