"""The comparison's plots show what the numbers say (issue #13, item 5): the bang-bang
chatter of pinv-clip, every joint's limit, which curves coincide, σ_min unfloored, the λ
line labelled, the deviation across the line in mm."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from qpik.experiments import compare, plots


@pytest.fixture(scope="module")
def two_link():
    sc = compare.Scenario(scene="two_link", duration=2.0).prepare()
    return sc, compare.run(sc, ["pinv-clip", "dls-clip", "qp"])


def test_pinv_clip_chatter_is_counted_and_drawn_signed(two_link):
    sc, res = two_link
    flips = plots.reversals_at_limit(res["pinv-clip"].qdot, sc.speed_limits)
    assert flips > 0.4 * len(res["pinv-clip"].t)  # reverses on nearly every tick after ~1 s
    assert plots.reversals_at_limit(res["dls-clip"].qdot, sc.speed_limits) == 0
    fig = plots._speeds_figure(plt, res, sc)
    ax = fig.axes[0]
    drawn = np.concatenate([line.get_ydata() for line in ax.get_lines()[:2]])
    assert drawn.min() < -0.99 * sc.speed_limits.max()  # the negative side is drawn
    assert "reversing at the limit" in ax.get_title(loc="left")
    plt.close(fig)


def test_coinciding_curves_are_named(two_link):
    _, res = two_link
    assert plots.coinciding(res) == {"qp": "dls-clip"}


def test_every_joint_limit_is_drawn_on_the_panda():
    sc = compare.Scenario(scene="panda", duration=0.1).prepare()
    res = compare.run(sc, ["dls-clip"])
    assert len(np.unique(sc.speed_limits)) == 2
    fig = plots._speeds_figure(plt, res, sc)
    levels = {round(float(line.get_ydata()[0]), 6) for line in fig.axes[0].get_lines()[7:]}
    assert {round(float(v), 6) for v in np.unique(sc.speed_limits)} <= levels
    plt.close(fig)


def test_sigma_min_is_not_floored_and_lambda_is_labelled(two_link):
    sc, res = two_link
    tr = res["pinv-clip"]
    tr.sigma_min[-1] = 1e-9  # below the old artificial floor of 1e-6
    fig = plots._sigma_figure(plt, res, sc)
    ax = fig.axes[0]
    assert min(float(np.min(line.get_ydata())) for line in ax.get_lines()) <= 1e-9
    assert any(t.get_text() == f"λ = {sc.damping:g}" for t in ax.texts)
    plt.close(fig)


def test_path_panel_is_in_mm_across(two_link):
    sc, res = two_link
    fig, ax = plt.subplots()
    plots._PathPanel(res, sc).draw(ax)
    assert "[mm]" in ax.get_ylabel() and "[m]" in ax.get_xlabel()
    plt.close(fig)
