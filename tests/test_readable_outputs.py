"""Outputs that say what they mean: demo frames (camera fit, overlays, contact sheet),
plot labels and data, one naming of the summary columns, progress bars."""

from __future__ import annotations

import io
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest
from PIL import Image

from handsim.bench.plots import heldout_top1, pair_label, success_within
from handsim.bench.summary import SUMMARY_COLUMNS, write_markdown
from handsim.bullet import look_at_view
from handsim.sim.config import SimConfig
from handsim.sim.demo import FILL, FOV_DEG, annotate, contact_sheet, fit_camera, project

REPO = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------ demo frames
@pytest.mark.parametrize(
    ("yaw", "pitch", "size"), [(35.0, 20.0, (640, 480)), (-80, -40, (300, 400))]
)
def test_fit_camera_fills_the_frame_with_the_points(yaw, pitch, size):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(200, 3)) * [0.05, 0.02, 0.08] + [0.3, -0.1, 0.2]
    target, distance = fit_camera(pts, yaw, pitch, size[0] / size[1])
    view = look_at_view(target, distance, yaw, pitch)
    proj = p.computeProjectionMatrixFOV(FOV_DEG, size[0] / size[1], 0.01, 5.0)
    px = project(pts, view, proj, size)
    ndc = np.abs(px / np.array(size) * 2 - 1)
    assert ndc.max() == pytest.approx(FILL, abs=1e-6)  # the tighter side is filled
    assert (ndc <= FILL + 1e-6).all()  # and nothing is cut off
    lo, hi = px.min(axis=0), px.max(axis=0)
    centre = (lo + hi) / 2 / np.array(size)
    assert np.abs(centre - 0.5).max() < 0.05  # centred


def test_project_matches_pybullets_camera_convention():
    """The target projects to the image centre; a point above it, higher in the image."""
    view = look_at_view([0.1, 0.2, 0.3], 0.5, 0.0, -30.0)
    proj = p.computeProjectionMatrixFOV(45.0, 4 / 3, 0.01, 5.0)
    (cx, cy), (_, uy) = project([[0.1, 0.2, 0.3], [0.1, 0.2, 0.35]], view, proj, (640, 480))
    assert (cx, cy) == pytest.approx((320, 240)) and uy < cy


def _result(success: bool):
    return SimpleNamespace(
        success=success,
        status="ok",
        protocol="disturb",
        reason="" if success else "object slipped under +x (worst +x: 61.0 mm, 3.0 deg)",
        displacement_mm={"+x": 61.0 if not success else 1.0},
        rotation_deg={"+x": 3.0},
    )


def _recorder():
    view = look_at_view([0, 0, 0], 0.4, 35.0, 20.0)
    proj = p.computeProjectionMatrixFOV(FOV_DEG, 4 / 3, 0.01, 5.0)
    return SimpleNamespace(view=view, projection=proj, _distance=0.4)


@pytest.mark.parametrize("success", [True, False])
def test_frames_carry_stage_verdict_push_and_trace(success):
    img = np.full((240, 320, 3), 255, np.uint8)
    trace = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.03, 0.01, 0.0]])
    meta = {
        "stage": "disturb +x",
        "time_s": 2.0,
        "stage_time_s": 0.5,
        "stage_duration_s": 2.0,
        "trace": trace,
    }
    out = np.asarray(annotate(img, meta, _result(success), _recorder(), SimConfig()), float)
    assert out.shape == img.shape
    top, bottom = out[:10], out[-10:]
    assert top.mean() < 200  # the dark stage banner
    r, g = bottom[..., 0].mean(), bottom[..., 1].mean()
    assert (g > r) if success else (r > g)  # green when it held, red when it failed
    middle = out[20:-20]
    orange = (middle[..., 0] > 200) & (middle[..., 1] > 120) & (middle[..., 2] < 60)
    red = (middle[..., 0] > 180) & (middle[..., 1] < 80) & (middle[..., 2] < 80)
    assert orange.sum() > 10 and red.sum() > 10  # the trace and the push arrow
    # a stage before the pushes: banners, no trace, no arrow
    calm = {**meta, "stage": "close", "trace": None}
    plain = np.asarray(annotate(img, calm, _result(success), _recorder(), SimConfig()), float)
    assert (plain[20:-20] == 255).all()


def test_contact_sheet_tiles_the_last_frame_of_each_stage():
    frames = [
        (stage, Image.new("RGB", (64, 48), colour))
        for stage, colour in [
            ("close", (255, 0, 0)),
            ("close", (0, 255, 0)),
            ("settle", (0, 0, 255)),
            ("disturb +x", (9, 9, 9)),
            ("disturb -x", (50, 50, 50)),
            ("disturb +y", (90, 90, 90)),
        ]
    ]
    sheet = np.asarray(contact_sheet(frames, columns=2))
    assert sheet.shape == (3 * 24, 2 * 32, 3)
    assert tuple(sheet[12, 16]) == (0, 255, 0)  # the last "close" frame, first
    assert tuple(sheet[12, 48]) == (0, 0, 255) and tuple(sheet[60, 16]) == (90, 90, 90)
    assert tuple(sheet[60, 48]) == (255, 255, 255)  # no sixth stage


# ------------------------------------------------------------------ plots
def test_bar_pairs_are_labelled_with_both_values_where_they_differ():
    assert pair_label(0.0, 1.0) == "0 / 1"  # the soup can: top-1 fails, some grasp holds
    assert pair_label(1 / 3, 2 / 3) == "0.33 / 0.67"
    assert pair_label(0.5, 0.5) == "0.5"


def test_success_within_the_first_k_grasps():
    def row(obj, seed, rank, ok):
        return {"planner": "a", "object": obj, "seed": seed, "rank": rank, "sim_success": ok}

    rows = [
        row("o1", "0", "0", "False"),
        row("o1", "0", "1", "False"),
        row("o1", "0", "2", "True"),
        row("o1", "1", "0", "True"),
        row("o2", "0", "-1", ""),  # no grasp: a failure at every k
        row("o2", "1", "0", "False"),
        {"planner": "b", "object": "o1", "seed": "0", "rank": "0", "sim_success": "True"},
    ]
    rates, n = success_within(rows, "a", "sim_success", [1, 2, 3, 5])
    assert n == 4 and rates == [0.25, 0.25, 0.5, 0.5]
    assert success_within(rows, "nobody", "sim_success", [1]) == ([], 0)


def drawn_figures(monkeypatch, draw) -> list:
    """The figures ``draw()`` closes, kept open to be read (the caller closes them): a
    PNG's text layer cannot be read back, so labels are checked on the figure drawn."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    draw()
    monkeypatch.undo()
    return figures


def test_the_plots_say_what_they_show(tmp_path, monkeypatch):
    """success_by_object labels each bar pair "top-1 / any" (the issue's soup can: top-1
    0, any 1), and the new plot exists."""
    import matplotlib.pyplot as plt

    from handsim.bench import plots

    summary = [
        {
            "planner": "synergy",
            "object": "ycb:005_tomato_soup_can",
            "top1_sim_success": 0.0,
            "topk_sim_success": 1.0,
        },
        {
            "planner": "synergy",
            "object": "ycb:025_mug",
            "top1_sim_success": 1.0,
            "topk_sim_success": 1.0,
        },
    ]
    (fig,) = drawn_figures(
        monkeypatch, lambda: plots.success_by_object(tmp_path / "s.png", summary, sim_on=True)
    )
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    texts += [ax.get_ylabel() for ax in fig.axes]
    texts += [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    plt.close(fig)
    assert "0 / 1" in texts and "1" in texts
    assert any("top1_sim_success" in t and "topk_sim_success" in t for t in texts)
    assert not any("top1_heldout_success" in t for t in texts)  # no held-out runs
    assert "success_vs_grasps_tried.png" in plots.PLOTS


def test_held_out_rates_are_ticked_on_the_top1_bars(tmp_path, monkeypatch):
    """With held-out validations the top-1 bars carry a black tick at that rate (the
    mug held at its planned pose, 1/3 of its perturbed runs), and the legend says so."""
    import matplotlib.pyplot as plt

    from handsim.bench import plots

    summary = [
        {
            "planner": "synergy",
            "object": o,
            "top1_sim_success": 1.0,
            "topk_sim_success": 1.0,
            "top1_heldout_success": h,
        }
        for o, h in (("ycb:025_mug", "0.3333"), ("ycb:011_banana", ""))  # as read from CSV
    ]
    (fig,) = drawn_figures(
        monkeypatch, lambda: plots.success_by_object(tmp_path / "s.png", summary, sim_on=True)
    )
    ax = fig.axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    ticks = [seg for c in ax.collections for seg in c.get_segments()]
    plt.close(fig)
    assert "top1_heldout_success (tick)" in legend
    (segment,) = ticks  # the banana has no held-out rate: no tick
    assert segment[0][1] == segment[1][1] == 0.3333 and segment[0][0] < 0 < segment[1][0]


def test_held_out_top1_counts_a_trial_without_grasp_as_zero():
    def row(obj, seed, rank, runs, rate):
        return {
            "planner": "a",
            "object": obj,
            "seed": seed,
            "rank": rank,
            "heldout_runs": runs,
            "heldout_success_rate": rate,
        }

    rows = [
        row("o1", "0", "0", "3", "1.0"),
        row("o1", "0", "1", "", ""),
        row("o1", "1", "0", "3", "0.3333333333333333"),
        row("o2", "0", "-1", "", ""),  # no grasp
    ]
    assert heldout_top1(rows, "a") == (1.0 + 1 / 3 + 0.0) / 3
    off = [dict(r, heldout_runs="0", heldout_success_rate="") for r in rows]
    assert heldout_top1(off, "a") is None
    assert heldout_top1(rows, "nobody") is None


def test_many_objects_wrap_onto_rows_instead_of_a_figure_metres_wide(tmp_path):
    """The catalogue (44 objects) with three planners: at most 24 inches wide, every
    object on some row."""
    from PIL import Image

    from handsim.bench import plots

    summary = [
        {"planner": p, "object": f"ycb:{i:03d}", "top1_sim_success": 0.5, "topk_sim_success": 1}
        for i in range(44)
        for p in ("a", "b", "c")
    ]
    path = tmp_path / "s.png"
    plots.success_by_object(path, summary, sim_on=True)
    width, height = Image.open(path).size
    assert width <= plots.MAX_WIDTH_IN * 110 + 1 and height > width / 4
    per_row = int(plots.MAX_WIDTH_IN / (0.6 * 3))
    assert height >= 4.0 * 110 * -(-44 // per_row) - 1  # one 4-inch row per 13 objects


# ------------------------------------------------------------------ naming
def test_summary_md_readme_and_csv_use_the_same_column_names(tmp_path):
    row = {c: 0.5 for c in SUMMARY_COLUMNS} | {"planner": "p", "object": "ALL", "failures": ""}
    md = tmp_path / "summary.md"
    write_markdown(md, [row], "t")
    lines = md.read_text().splitlines()
    header = next(line for line in lines if line.startswith("| planner"))
    # every csv column but the failures and the spreads, which share their rate's cell
    assert [h.strip() for h in header.strip("|").split("|")] == [
        c for c in SUMMARY_COLUMNS if c != "failures" and not c.endswith("_seed_sd")
    ]
    cells = [h.strip() for h in lines[lines.index(header) + 2].strip("|").split("|")]
    names = [h.strip() for h in header.strip("|").split("|")]
    assert cells[names.index("top1_sim_success")] == "0.5 ± 0.50"
    readme = (REPO / "README.md").read_text()
    results = readme.split("## Results", 1)[1]
    table_head = next(line for line in results.splitlines() if line.startswith("| planner"))
    names = [h.strip() for h in table_head.strip("|").split("|")]
    assert set(names) <= set(SUMMARY_COLUMNS), set(names) - set(SUMMARY_COLUMNS)
    assert "physics success" not in table_head and "top1 sim success" not in table_head


# ------------------------------------------------------------------ progress
class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_draws_on_a_terminal_and_is_silent_otherwise(monkeypatch):
    from handsim.cli import progress

    for stream, quiet, shown in [
        (_Terminal(), False, True),
        (_Terminal(), True, False),
        (io.StringIO(), False, False),
    ]:
        monkeypatch.setattr("sys.stderr", stream)
        with progress.steps("plan", ["load", "plan"], quiet=quiet) as step:
            step("load hand")
            step("synergy: planning")
        text = stream.getvalue()
        assert bool(text) is shown, (quiet, text)
        if shown:
            assert "plan" in text and "synergy: planning" in text


def test_commands_that_take_long_have_quiet(capsys):
    from handsim.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices
    for name in ("plan", "simulate", "demo", "report"):
        assert "--quiet" in sub[name].format_help(), name
    objects = sub["objects"]._subparsers._group_actions[0].choices
    assert "--quiet" in objects["check"].format_help()
    help_text = sub["quality"].format_help()
    assert "``" not in help_text and re.search(r"points \(n x 3, m\)", help_text)
