"""Figures that explain themselves: the title names the scenario and the verdict, every curve is
named in a legend (the orbit's coordinate, each constraint row with its unit, each joint with its
torque unit), the desired orbit is labelled with its kind; and the sweep's figure is titled with
the scenario and the verdicts' counts."""

import matplotlib.pyplot as plt
import pytest

from vddo import scenario
from vddo.viz.figures import run_figure_objects, run_figures


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]


@pytest.fixture(scope="module")
def spiric():
    sc = scenario.load("planar3_joint_spiric")
    tr = sc.run(t_final=3.0)
    return sc, tr, sc.summarize(tr)


def test_time_series_names_every_curve_with_its_unit(spiric):
    sc, tr, summ = spiric
    figs = dict(run_figure_objects(tr, sc.orbits, sc.orbit_coordinates, (), sc, summ))
    try:
        ts = figs["time_series"]
        head = ts._suptitle.get_text()
        assert head.startswith("planar3_joint_spiric: ") and summ["verdict"] in head
        texts = _legend_texts(ts)
        for term in sc.cmap.terms:  # each constraint row, with its unit
            assert f"{term.name} [{term.unit}]" in texts, (term.name, texts)
        for j in sc.robot.joint_names:  # each joint's torque, in N·m (all revolute here)
            assert f"{j} [N·m]" in texts, (j, texts)
        assert sc.orbit_coordinates[0] in texts  # ξ of the orbit's coordinate
        lines = [
            ln for ax in ts.axes for ln in ax.get_lines() if not ln.get_label().startswith("_")
        ]
        assert len(lines) == len(texts)  # no curve without a name, no name without a curve
        pp = figs["phase_portrait"]
        labels = _legend_texts(pp)
        assert f"desired orbit ({sc.orbits[0].name})" in labels and "closed loop" in labels
        assert summ["verdict"] in pp._suptitle.get_text()
    finally:
        for f in figs.values():
            plt.close(f)


def test_repeated_row_names_are_told_apart():
    """ur5_line_energy's three tool angles share one name; the legend says about which axis."""
    sc = scenario.load("ur5_line_energy")
    tr = sc.run(t_final=0.05)
    figs = dict(run_figure_objects(tr, (), (), (), sc, sc.summarize(tr)))
    try:
        texts = _legend_texts(figs["time_series"])
        angles = [t for t in texts if ".angle" in t]
        assert len(angles) == 3 and len(set(angles)) == 3, angles
        assert all(t.endswith("[rad]") for t in angles)
        assert "energy" in figs["time_series"]._suptitle.get_text()
    finally:
        for f in figs.values():
            plt.close(f)


def test_written_figures_are_pngs_and_the_sweep_is_titled(spiric, tmp_path):
    from PIL import Image

    from vddo.analysis.sweep_figures import figures, heading

    sc, tr, summ = spiric
    paths = run_figures(tr, tmp_path, sc.orbits, sc.orbit_coordinates, (), sc, summ)
    assert [p.name for p in paths] == ["phase_portrait.png", "time_series.png"]
    for p in paths:
        w, h = Image.open(p).size
        assert w > 400 and h > 300
    rows = [
        {"a": 0.0, "b": 1.0, "verdict": "converged", "orbit_distance_rms": 1e-3},
        {"a": 1.0, "b": 1.0, "verdict": "diverged", "orbit_distance_rms": 1.0},
        {"a": 1.0, "b": 2.0, "verdict": "converged", "orbit_distance_rms": 2e-3},
    ]
    assert heading(rows, "demo") == "demo: 3 points — 2 converged, 1 diverged"
    (png,) = figures(rows, ["a", "b"], tmp_path, "demo")
    assert png.name == "sweep_map.png" and png.stat().st_size > 10_000


@pytest.mark.parametrize("beyond", [False, True], ids=["within_the_canvas", "beyond_it"])
def test_cropped_save_is_matplotlibs_tight_box(tmp_path, beyond):
    """save_figure(tight=True) draws once and crops (or, where a legend leaves the canvas, uses
    matplotlib's bbox_inches="tight"): the same picture size as matplotlib's, to a pixel or
    two of rounding, legends and labels inside it."""
    from PIL import Image

    from vddo.viz.figures import save_figure

    def make():
        fig, ax = plt.subplots(figsize=(6.0 if beyond else 9.0, 3.0))
        fig.subplots_adjust(right=0.6 if not beyond else 0.9)
        for k in range(3):
            ax.semilogy([0, 1], [10.0**-k, 10.0 ** (-k - 3)], label=f"a long curve name {k}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.set_ylabel("a label")
        fig.suptitle("a title")
        return fig

    ours = save_figure(make(), tmp_path / "ours.png", tight=True)
    ref = make()
    ref.savefig(tmp_path / "ref.png", dpi=110, bbox_inches="tight")
    plt.close(ref)
    (w, h), (w0, h0) = Image.open(ours).size, Image.open(tmp_path / "ref.png").size
    # the 0.1 in (11 px) padding is cut where the canvas ends (above the title), nothing else
    assert abs(w - w0) <= 2 and -11 <= h - h0 <= 2, ((w, h), (w0, h0))


def test_log_tick_labels_are_plain_text(spiric):
    """The log axes' tick labels as matplotlib's mathtext sets them, "10⁻³", without mathtext."""
    sc, tr, summ = spiric
    figs = dict(run_figure_objects(tr, sc.orbits, sc.orbit_coordinates, (), sc, summ))
    try:
        ts = figs["time_series"]
        ts.canvas.draw()
        logs = [ax for ax in ts.axes if ax.get_yscale() == "log"]
        assert logs
        for ax in logs:
            shown = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
            sup = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
            decades = {"10" + str(e).translate(sup) for e in range(-20, 5)}
            assert len(shown) >= 2 and set(shown) <= decades, shown
            assert not any("$" in t for t in shown)
    finally:
        for f in figs.values():
            plt.close(f)


def test_the_crop_cuts_only_background_and_keeps_the_padding(spiric, tmp_path):
    """A run's figures saved cropped are their canvas' own pixels: what is cut away is all
    background, and what is kept is the ink with 0.1 in (11 px at 110 dpi) of it on every side
    (the canvas drawn in full by matplotlib, uncropped, is the reference)."""
    import numpy as np
    from PIL import Image

    from vddo.viz.figures import ink_box, save_figure

    sc, tr, summ = spiric
    for name, fig in run_figure_objects(tr, sc.orbits, sc.orbit_coordinates, (), sc, summ):
        fig.savefig(tmp_path / "full.png", dpi=110)  # the whole canvas
        full = np.asarray(Image.open(tmp_path / "full.png").convert("RGBA"))
        ours = np.asarray(Image.open(save_figure(fig, tmp_path / f"{name}.png", tight=True)))
        r0, r1, c0, c1 = ink_box(full)
        assert ours.shape == (r1 - r0 + 1 + 22, c1 - c0 + 1 + 22, 4), name
        assert np.array_equal(ours, full[r0 - 11 : r1 + 12, c0 - 11 : c1 + 12]), name
        rest = full.copy()
        rest[r0 : r1 + 1, c0 : c1 + 1] = full[0, 0]
        assert (rest == full[0, 0]).all()  # nothing drawn outside the ink's box


def test_ink_box_is_the_box_of_what_differs_from_the_corner():
    import numpy as np

    from vddo.viz.figures import ink_box

    rng = np.random.default_rng(3)
    for _ in range(50):
        img = np.full((int(rng.integers(5, 40)), int(rng.integers(5, 40)), 4), 255, np.uint8)
        assert ink_box(img) is None
        pts = [(int(rng.integers(1, img.shape[0])), int(rng.integers(1, img.shape[1])))]
        pts += [(int(rng.integers(1, img.shape[0])), int(rng.integers(1, img.shape[1])))]
        for (r, c), ch in zip(pts, rng.integers(0, 4, 2), strict=True):
            img[r, c, ch] = 254  # one channel of one pixel off by one is ink
        rows, cols = [r for r, _ in pts], [c for _, c in pts]
        assert ink_box(img) == (min(rows), max(rows), min(cols), max(cols))
