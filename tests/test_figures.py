"""What the figures show (the Figure objects, captured before they are saved): the footprint with
no landing, with no dispersion and in linear-only mode, its legend and drawing order, the ground
track's markers, both dynamic-pressure peaks, the tracking panels, the histograms."""

import warnings

import numpy as np
import pytest

import rocketjax as rj
from rocketjax.io import maps, plots, products

SMALL = {"solver": {"powered_steps": 100, "coast_step_s": 4.0}}


@pytest.fixture()
def figures(monkeypatch):
    """Every Figure saved, by file name."""
    got = {}

    def keep(fig, path):
        got[str(path).rsplit("/", 1)[-1]] = fig
        return path

    monkeypatch.setattr(plots, "save_figure", keep)
    monkeypatch.setattr(maps, "save_figure", keep)
    return got


def _footprint(tmp_path, figures, extra, n=24, method="mc", solver=SMALL):
    sc = rj.scenario_from_dict({**solver, **extra})
    result = rj.monte_carlo(sc, n, 1, method)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no matplotlib UserWarning (e.g. an empty legend)
        products.write_footprint_files(result, tmp_path)
    return sc, result, figures["footprint.png"]


def test_footprint_without_a_landing_shows_the_launch_site(tmp_path, figures):
    sc, result, fig = _footprint(tmp_path, figures, {"launch": {"elevation_deg": 5.0}})
    assert result.statistics["n_landed"] == 0
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    lat, lon = sc.launch["latitude_deg"], sc.launch["longitude_deg"]
    assert x0 < lon < x1 and y0 < lat < y1  # not 0 N 0 E
    assert any("no sample landed" in t.get_text() for t in ax.texts)
    # the legend is below the panels (off the samples)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["launch site"]


def test_footprint_legend_and_drawing_order(tmp_path, figures):
    _, _, fig = _footprint(tmp_path, figures, {}, method="both")
    ax = fig.axes[0]
    assert ax.get_legend() is None  # the legend is below the panels, off the samples
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert sum("sigma" in x for x in labels) == 6  # one entry per ellipse
    samples = ax.collections[0]
    rings = [line for line in ax.lines if "sigma" in line.get_label()]
    assert len(rings) == 6 and all(samples.get_zorder() > r.get_zorder() for r in rings)
    assert all(r.get_linewidth() <= 1.5 for r in rings)  # thin outlines
    assert len({r.get_color() for r in rings}) == 6  # each told apart


def test_footprint_ellipses_of_any_probability_each_have_a_colour(tmp_path, figures):
    from rocketjax.cli.footprint import with_probabilities

    sc = rj.scenario_from_dict(SMALL)
    result = with_probabilities(rj.monte_carlo(sc, 24, 1, "both"), [0.5, 0.9, 0.999, 0.9999])
    maps.plot_footprint(tmp_path / "footprint.png", result)
    fig = figures["footprint.png"]
    rings = [line for line in fig.axes[0].lines if "sigma" in line.get_label()]
    assert len(rings) == 14 and len({r.get_color() for r in rings}) == 14
    # the local panel is to scale: one km is as long across as along
    local = fig.axes[1]
    fig.canvas.draw()
    box = local.get_window_extent()
    (x0, x1), (y0, y1) = local.get_xlim(), local.get_ylim()
    assert (box.width / (x1 - x0)) == pytest.approx(box.height / (y1 - y0), rel=1e-6)
    assert "to scale" in local.get_title()


def test_footprint_of_no_dispersion_has_no_float_noise_axes(tmp_path, figures):
    _, result, fig = _footprint(tmp_path, figures, {"dispersion": {}})
    assert np.allclose(result.statistics["cov_en_km2"], 0.0, atol=1e-20)  # every sample alike
    ax, local = fig.axes[0], fig.axes[1]
    assert np.ptp(ax.get_xlim()) >= maps.MIN_MAP_SPAN_DEG * 0.99
    assert np.ptp(local.get_xlim()) >= maps.MIN_LOCAL_SPAN_KM * 0.99
    fig.canvas.draw()
    for a in (ax, local):
        assert a.xaxis.get_offset_text().get_text() == ""
        assert a.yaxis.get_offset_text().get_text() == ""


def test_linear_only_local_frame_says_what_its_centre_is(tmp_path, figures):
    _, _, fig = _footprint(tmp_path, figures, {}, method="linear")
    title = fig.axes[1].get_title()
    assert "linear-covariance centre" in title and "mean" in title.split("(")[1]


def test_histograms_show_the_nominal_and_the_dispersed_inputs(tmp_path, figures):
    _, result, _ = _footprint(tmp_path, figures, {}, solver={})  # a trustworthy nominal
    assert result.nominal["status"] == "landed"
    fig = figures["histograms.png"]
    visible = [a for a in fig.axes if a.get_visible()]
    assert len(visible) == 4 + len(result.scenario.dispersion.names())
    inputs = [a for a in visible if " flown [" in a.get_xlabel()]
    assert sorted(a.get_xlabel() for a in inputs) == sorted(
        maps.input_label(k, " flown") for k in result.scenario.dispersion.names())
    assert "launch azimuth flown [deg]" in [a.get_xlabel() for a in inputs]
    red = [a for a in visible if any(line.get_color() == "tab:red" for line in a.lines)]
    assert len(red) == len(visible)  # the nominal value on every panel


@pytest.fixture(scope="module")
def nominal_result():
    return rj.nominal(rj.default_scenario())


def test_ground_track_launch_is_drawn_over_the_station(tmp_path, figures, nominal_result):
    products.write_nominal_files(nominal_result, tmp_path)
    ax = figures["ground_track.png"].axes[0]
    by = {line.get_label(): line for line in ax.lines}
    assert by["launch"].get_zorder() > by["ground station"].get_zorder()
    assert ax.lines.index(by["launch"]) > ax.lines.index(by["ground station"])


def test_dynamic_pressure_marks_both_peaks_and_tracking_has_slant_range(tmp_path, figures,
                                                                        nominal_result):
    products.write_nominal_files(nominal_result, tmp_path)
    ax = figures["dynamic_pressure.png"].axes[0]
    labels = [line.get_label() for line in ax.lines]
    assert any(x.startswith("max q") for x in labels)
    ascent = [line for line in ax.lines if line.get_label().startswith("ascent peak")]
    assert len(ascent) == 1
    t_peak = float(ascent[0].get_xdata()[0])
    assert 0.0 < t_peak < nominal_result.doc["apogee_time_s"]
    tr = figures["tracking.png"]
    assert [a.get_ylabel() for a in tr.axes] == ["Azimuth (deg)", "Elevation (deg)",
                                                 "Slant range (km)"]


def test_world_map_keeps_points_moved_across_the_antimeridian():
    """A wide set of landings straddling the antimeridian (display_lon moves it into [0, 360))
    stays on the world map: its x axis runs 0 .. 360 instead of -180 .. 180."""
    lat = np.array([20.0, 22.0, 25.0, -10.0, -5.0])
    lon = np.array([30.6, 32.7, 87.3, -178.4, -166.4])
    show = maps.display_lon(lon)
    fig = plots.new_figure((6, 4))
    ax = fig.add_subplot()
    maps.set_map_axes(ax, lat, show(lon), 0.0)
    x0, x1 = ax.get_xlim()
    assert x0 <= show(lon).min() and show(lon).max() <= x1
    fig2 = plots.new_figure((6, 4))
    ax2 = fig2.add_subplot()
    maps.set_map_axes(ax2, lat, lon, 0.0)  # as given: the usual -180 .. 180
    assert ax2.get_xlim() == (-180.0, 180.0)


def test_one_key_sweep_draws_its_outputs_against_the_swept_value(tmp_path, figures):
    from rocketjax.analysis.sweep import grid_sweep

    sc = rj.scenario_from_dict(SMALL)
    result = grid_sweep(sc, [("elevation_deg", np.array([20.0, 50.0, 60.0, 70.0]))])
    maps.plot_sweep(tmp_path / "sweep.png", result)
    fig = figures["sweep.png"]
    assert [a.get_ylabel() for a in fig.axes] == ["range [km]", "flight time [s]",
                                                  "landing latitude [deg N]",
                                                  "landing longitude [deg E]"]
    assert fig.axes[-1].get_xlabel() == "launch elevation [deg]"
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert "landed" in labels
    assert any("not landed" in x for x in labels)  # 20 deg comes down under thrust
    fig.canvas.draw()  # constrained layout: every label inside the figure
    width = fig.bbox.width
    for a in fig.axes:
        box = a.xaxis.label.get_window_extent()
        assert box.x0 >= 0 and box.x1 <= width and box.y0 >= 0


def test_iip_colour_bar_is_as_tall_as_the_map(tmp_path, figures):
    from rocketjax.analysis.corridor import iip_trace

    sc = rj.scenario_from_dict(SMALL)
    maps.plot_iip(tmp_path / "iip.png", iip_trace(sc, every_s=10.0),
                  launch=(sc.launch["latitude_deg"], sc.launch["longitude_deg"]))
    fig = figures["iip.png"]
    fig.canvas.draw()
    ax = fig.axes[0]
    (cax,) = ax.child_axes  # the colour bar, an inset of the map
    a, c = ax.get_window_extent(), cax.get_window_extent()
    assert c.height == pytest.approx(a.height, abs=1.0) and c.y0 == pytest.approx(a.y0, abs=1.0)
