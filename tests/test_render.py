"""psoviz.render on the real headless Rerun viewer: the pictures say what the recording holds.

Skip policy: when the machine has no Vulkan adapter, the viewer cannot render at all; the
render tests are then skipped with the reason, unless PSOVIZ_REQUIRE_RENDER=1, which makes
them fail (CI machines that must produce figures set it). Any other render failure fails.
"""

from __future__ import annotations

import io
import os
import time
from pathlib import Path

import numpy as np
import pytest

import psoviz
from psoviz import InputError, RecordingError
from psoviz.formats.rrd import schema
from psoviz.render import (
    VIEWS,
    NoAdapterError,
    RecordingInfo,
    RenderError,
    Viewer,
    animate,
    camera_3d,
    check_renderer,
    frame_iterations,
    make_gif,
    read_recording_info,
    render,
)

from PIL import Image
from psoviz.formats.rrd import scene as rerun_scene, recorder as rerun_sink

from helpers import ROOT
SIZE = (1600, 900)
# The recorder's colours (RGB), as rerun_scene draws them.
OBSTACLE = rerun_scene.OBSTACLE_RGB[:3]
GBEST = rerun_scene.GBEST_RGBA[:3]
OPTIMUM = rerun_scene.OPTIMUM_RGBA[:3]
START = rerun_scene.START_RGBA[:3]
GOAL = rerun_scene.GOAL_RGBA[:3]
TOLERANCE = 12  # per channel: the colours come out exact, antialiased edges aside


# --- fixtures ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scenario() -> psoviz.Scenario:
    return psoviz.load_scenario(ROOT / "scenarios" / "one_obstacle.yaml").with_pso(particles=20, iterations=20)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory, scenario: psoviz.Scenario) -> Path:
    path = tmp_path_factory.mktemp("recording") / "r.rrd"
    psoviz.plan(scenario, observers=[rerun_sink.RerunRecorder(path)])
    return path


@pytest.fixture(scope="module")
def pictures(renderer: None, recording: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """Every view of the recording at its last iteration, as (H, W, 3) uint8 arrays."""
    out = tmp_path_factory.mktemp("pictures")
    began = time.perf_counter()
    files = render(recording, out, views=VIEWS, size=SIZE)
    seconds = time.perf_counter() - began
    print(f"render: {len(files)} views at {SIZE[0]}x{SIZE[1]} in {seconds:.2f} s")
    assert [f.name for f in files] == [f"r-{view}.png" for view in VIEWS]
    return {view: _pixels(path) for view, path in zip(VIEWS, files)}


def _pixels(png: Path | bytes) -> np.ndarray:
    source = io.BytesIO(png) if isinstance(png, bytes) else png
    return np.asarray(Image.open(source).convert("RGB"))


def _mask(image: np.ndarray, colour: tuple[int, ...], tolerance: int = TOLERANCE) -> np.ndarray:
    return np.abs(image.astype(int) - np.array(colour[:3])).max(axis=2) <= tolerance


def _to_pixel(info: RecordingInfo, image: np.ndarray, x: float, y: float) -> tuple[float, float]:
    """World (x, y), y up, to (column, row) in the 2D view.

    The 2D view shows at least the visual bounds [-m, W + m] x [-m, H + m] (m = 3 % of the
    extent, as psoviz.render sets them), scaled uniformly and centred in the picture.
    """
    rows, columns = image.shape[:2]
    margin = 0.03 * max(info.width, info.height)
    scale = min(columns / (info.width + 2 * margin), rows / (info.height + 2 * margin))
    return columns / 2 + (x - info.width / 2) * scale, rows / 2 - (y - info.height / 2) * scale


def _around(image: np.ndarray, column: float, row: float, radius: int) -> np.ndarray:
    c, r = int(round(column)), int(round(row))
    return image[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1]


# --- pictures of a real recording ---------------------------------------------------------------


def test_each_view_is_a_png_of_exactly_the_requested_size(pictures: dict[str, np.ndarray]) -> None:
    for view, image in pictures.items():
        assert image.shape == (SIZE[1], SIZE[0], 3), view


def test_no_view_is_blank(pictures: dict[str, np.ndarray]) -> None:
    for view, image in pictures.items():
        packed = image.astype(np.int32)
        colours = np.unique((packed[..., 0] << 16) | (packed[..., 1] << 8) | packed[..., 2])
        assert len(colours) > 50, f"{view}: only {len(colours)} colours"
        assert image.std() > 10, f"{view}: nearly uniform"


def test_the_obstacle_colour_fills_the_obstacle_where_the_visual_bounds_put_it(
    pictures: dict[str, np.ndarray], recording: Path, scenario: psoviz.Scenario
) -> None:
    image, info = pictures["2d"], read_recording_info(recording)
    (obstacle,) = scenario.obstacles
    column, row = _to_pixel(info, image, *obstacle.center)
    inside = _mask(_around(image, column, row, 6), OBSTACLE)
    assert inside.mean() > 0.8, f"obstacle colour {OBSTACLE} not at pixel ({column:.0f}, {row:.0f})"
    # ...and not across the whole map: a cell away from the obstacle is free space.
    free_column, free_row = _to_pixel(info, image, obstacle.center[0] + 3, obstacle.center[1] - 2)
    assert _mask(_around(image, free_column, free_row, 3), OBSTACLE).mean() < 0.2


def test_start_and_goal_are_drawn_at_their_positions(
    pictures: dict[str, np.ndarray], recording: Path, scenario: psoviz.Scenario
) -> None:
    image, info = pictures["2d"], read_recording_info(recording)
    for name, point, colour in (("start", scenario.start, START), ("goal", scenario.goal, GOAL)):
        column, row = _to_pixel(info, image, *point)
        assert _mask(_around(image, column, row, 4), colour).any(), f"{name} {colour} not near ({column:.0f}, {row:.0f})"


def test_the_gbest_path_and_the_exact_optimum_are_both_in_the_2d_view(pictures: dict[str, np.ndarray]) -> None:
    image = pictures["2d"]
    assert _mask(image, GBEST).sum() > 500, "no gbest colour"
    assert _mask(image, OPTIMUM).sum() > 300, "no optimum colour"


def test_the_3d_view_shows_the_gbest_and_differs_from_the_2d_view(pictures: dict[str, np.ndarray]) -> None:
    two, three = pictures["2d"], pictures["3d"]
    assert _mask(three, GBEST, tolerance=40).sum() > 200, "no gbest colour in 3D"
    different = np.abs(two.astype(int) - three.astype(int)).max(axis=2) > 30
    assert different.mean() > 0.2


def test_the_metrics_view_is_a_dark_plot_with_lines(pictures: dict[str, np.ndarray]) -> None:
    image = pictures["metrics"]
    assert np.median(image) < 40  # the viewer's dark plot background
    assert _mask(image, OPTIMUM, tolerance=40).sum() > 300  # the optimal length reference line


def test_an_earlier_iteration_shows_another_swarm(
    renderer: None, recording: Path, pictures: dict[str, np.ndarray], tmp_path: Path
) -> None:
    (first,) = render(recording, tmp_path, views=["2d"], iteration=0, size=SIZE)
    assert first.name == "r-2d-0.png"
    earlier, last = _pixels(first), pictures["2d"]
    assert earlier.shape == last.shape
    assert (np.abs(earlier.astype(int) - last.astype(int)).max(axis=2) > 30).mean() > 0.005


def test_an_odd_size_is_honoured_to_the_pixel(renderer: None, recording: Path) -> None:
    with Viewer(recording, "2d", (641, 361)) as viewer:
        assert _pixels(viewer.shot()).shape == (361, 641, 3)


def test_closing_a_viewer_leaves_no_process_behind(renderer: None, recording: Path) -> None:
    viewer = Viewer(recording, "2d", (320, 180))
    group = viewer._process.process.pid
    viewer.shot()
    viewer.close()
    viewer.close()  # twice is fine
    with pytest.raises(ProcessLookupError):
        os.killpg(group, 0)


def test_an_animation_has_one_frame_per_iteration_asked_for(renderer: None, recording: Path, tmp_path: Path) -> None:
    began = time.perf_counter()
    out = animate(recording, tmp_path / "run.gif", view="2d", iterations=[0, 5, 10, 20], size=(320, 180))
    print(f"animate: 4 frames at 320x180 in {time.perf_counter() - began:.2f} s")
    gif = Image.open(out)
    assert gif.n_frames == 4
    assert gif.size == (320, 180)


def test_a_missing_vulkan_adapter_is_a_render_error_that_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("VK_ICD_FILENAMES", "/nonexistent/icd.json")
    try:
        check_renderer()
    except NoAdapterError as exc:
        assert "apt-get install mesa-vulkan-drivers" in str(exc)
        assert isinstance(exc, RenderError) and isinstance(exc, psoviz.PsovizError) and exc.exit_code == 2
    else:
        if os.environ.get("PSOVIZ_REQUIRE_RENDER") == "1":  # CI knows its machine: no silent pass there
            pytest.fail("the viewer rendered without any Vulkan driver: the no-adapter path went untested")
        pytest.skip("the viewer renders without any Vulkan driver here (another backend)")


# --- no viewer needed -------------------------------------------------------------------------


def test_recording_info_reads_the_world_and_the_iterations(recording: Path, scenario: psoviz.Scenario) -> None:
    info = read_recording_info(recording)
    assert (info.width, info.height) == (scenario.width, scenario.height)
    assert info.start == scenario.start
    assert (info.first_iteration, info.last_iteration) == (0, 20)
    assert f"/{schema.GBEST_PATH}" in info.entities


def test_an_iteration_outside_the_recording_is_an_input_error(recording: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"iteration 21 is not in .*\(iterations 0\.\.20\)"):
        render(recording, tmp_path, iteration=21)


def test_an_unknown_view_is_an_input_error(recording: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown view 'top'"):
        render(recording, tmp_path, views=["top"])


def test_a_size_that_is_not_two_pixel_counts_is_an_input_error(recording: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="size"):
        render(recording, tmp_path, size=(1600,))


def test_a_file_that_is_not_a_recording_is_a_recording_error(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.rrd"
    bogus.write_text("not rerun")
    with pytest.raises(RecordingError, match="bogus.rrd"):
        read_recording_info(bogus)
    with pytest.raises(RecordingError, match="no such recording"):
        read_recording_info(tmp_path / "missing.rrd")


def test_the_3d_camera_looks_at_the_grid_centre_from_behind_the_start_corner() -> None:
    info = RecordingInfo("psoviz", "r", 0, 10, 10.0, 6.0, (0.5, 0.5), frozenset())
    eye, target = camera_3d(info)
    assert target[:2] == (5.0, 3.0)
    assert eye[0] < 0 and eye[1] < 0 and eye[2] > 0  # behind the start's corner, above the floor
    far = camera_3d(RecordingInfo("psoviz", "r", 0, 10, 10.0, 6.0, (9.5, 5.5), frozenset()))[0]
    assert far[0] > 10 and far[1] > 6


def test_frames_spread_evenly_from_the_first_to_the_last_iteration() -> None:
    info = RecordingInfo("psoviz", "r", 0, 100, 10.0, 10.0, None, frozenset())
    assert frame_iterations(info, 5) == [0, 25, 50, 75, 100]
    assert frame_iterations(info, 1) == [100]
    assert frame_iterations(RecordingInfo("psoviz", "r", 0, 3, 1.0, 1.0, None, frozenset()), 30) == [0, 1, 2, 3]


def test_make_gif_holds_the_last_frame(tmp_path: Path) -> None:
    frames = []
    for shade in (0, 128, 255):
        buffer = io.BytesIO()
        Image.new("RGB", (8, 8), (shade, shade, shade)).save(buffer, format="PNG")
        frames.append(buffer.getvalue())
    out = make_gif(frames, tmp_path / "g.gif", fps=10, hold_last=2.0)
    gif = Image.open(out)
    assert gif.n_frames == 3
    gif.seek(2)
    assert gif.info["duration"] == 2000
