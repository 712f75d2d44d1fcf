"""Simulation-based regression: the closed-chain plant follows the plan; the recording renders."""

import os
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest

from cmms_drake import CmmsError, three_planar_arms
from cmms_drake.planning import plan
from cmms_drake.simulation import simulate
from conftest import plan_for

#: The paper's method per case.
CASES = [("5.1", "old"), ("5.2", "lpp"), ("5.3", "old")]


@pytest.fixture(scope="module")
def results():
    return {(case, method, pd): simulate(plan_for(case, method), pd=pd)
            for case, method in CASES for pd in (True, False)}


@pytest.mark.parametrize("case, method", CASES)
def test_pd_tracks_the_plan_within_millimetres(results, case, method):
    result = results[(case, method, True)]
    plan = plan_for(case, method)
    assert result.times[-1] == pytest.approx(plan.traversal_time + 0.2, abs=2e-3)
    assert result.max_tracking_error < 5e-3       # m; measured 1.0-1.6 mm
    assert result.final_error < 1e-3              # the final pose is reached
    np.testing.assert_allclose(result.object_positions[-1], result.planned_object_positions[-1], atol=1e-3)
    limits = plan.scenario.torque_limits_array.ravel()
    assert np.all(np.abs(result.torques) <= limits + 1e-9)
    # The plan drives the arms at their limits: saturation is reached, not merely approached.
    assert np.isclose(np.abs(result.torques), limits).any()


@pytest.mark.parametrize("case, method", CASES)
def test_pure_feedforward_drifts_but_stays_close(results, case, method):
    feedforward, tracked = results[(case, method, False)], results[(case, method, True)]
    # Measured: 3-6 mm at the end of the hold without feedback (the weld is compliant, the
    # plan is sampled): larger than with PD, yet the plan alone carries the bar.
    assert tracked.max_tracking_error < feedforward.max_tracking_error < 2e-2


def render(html, tmp_path):
    """A headless-Chromium screenshot of a Meshcat recording, as an RGB array (H, W, 3)."""
    chromium = shutil.which("chromium")
    if chromium is None:
        if os.environ.get("CI"):
            pytest.fail(".ci/run installs chromium; it is missing")
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    shot = tmp_path / "shot.png"
    # A wall-clock wait (--timeout), not --virtual-time-budget: with the 20 MB UR5 recording (its
    # meshes) the virtual-time budget stalled in 2 of 4 renders, the wall-clock wait in none of 4.
    waits = ["--timeout=20000"] * 3
    for attempt, wait in enumerate(waits):
        try:
            subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                            "--use-angle=swiftshader", "--disable-background-networking",
                            "--disable-component-update", "--no-first-run",
                            f"--user-data-dir={tmp_path / f'profile{attempt}'}", wait,
                            "--window-size=800,600", f"--screenshot={shot}", html.as_uri()],
                           check=True, capture_output=True, timeout=60)
            break
        except subprocess.TimeoutExpired:
            if attempt == len(waits) - 1:
                raise
    return matplotlib.image.imread(shot)[..., :3]


def test_recording_renders_in_headless_chromium(tmp_path):
    html = tmp_path / "recording.html"
    result = simulate(plan_for("5.1", "old"), html_path=str(html))
    assert result.html_path == str(html) and html.stat().st_size > 10_000
    image = render(html, tmp_path)
    # Meshcat's background and grid are grey; the arms are blue and the bar red.
    blue = (image[..., 2] - image[..., 0] > 0.25).mean()
    red = (image[..., 0] - image[..., 2] > 0.4).mean()
    assert blue > 0.005 and red > 0.0002, (blue, red)


def test_three_arms_track_their_plan_and_render(tmp_path):
    system = three_planar_arms()
    result = plan(system, "lpp", num_gridpoints=100)
    html = tmp_path / "three_arms.html"
    run = simulate(result, html_path=str(html))
    assert run.torques.shape[1] == 9
    assert run.max_tracking_error < 5e-3  # m; measured 2.1 mm
    assert run.final_error < 1e-3
    image = render(html, tmp_path)
    blue = (image[..., 2] - image[..., 0] > 0.25).mean()
    assert blue > 0.005, blue


@pytest.mark.parametrize("options, message", [({"time_step": 0.0}, "time_step must be a positive"),
                                              ({"hold": -1.0}, "hold must be >= 0")])
def test_bad_simulation_options(options, message):
    with pytest.raises(CmmsError, match=message):
        simulate(plan_for("5.1", "old"), **options)
