"""psoviz.gallery and `psoviz gallery`: the paper's environments, run, rendered and tabulated.

Skip policy (as in test_render.py): without a Vulkan adapter the viewer cannot render at all;
the tests that render are then skipped with the reason, unless PSOVIZ_REQUIRE_RENDER=1, which
makes them fail. Any other render failure fails.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import psoviz
from psoviz import InputError
from psoviz.cli import main
from psoviz.gallery import (
    PAPER,
    Gallery,
    GalleryEntry,
    build_gallery,
    compress_png,
    eased_iterations,
    map_size,
    readme_text,
    table_row,
)

from helpers import PAPER_SCENARIOS, SCENARIOS

from PIL import Image

pytestmark = pytest.mark.slow  # processes, the viewer or a cluster

TINY = {"particles": 10, "iterations": 10}
SIZE = (320, 200)
GIF_SIZE = (160, 160)


@pytest.fixture(scope="module")
def gallery(renderer: None, tmp_path_factory: pytest.TempPathFactory) -> Gallery:
    """One environment, a tiny swarm, small pictures and a 4-frame GIF."""
    out = tmp_path_factory.mktemp("figures")
    lines: list[str] = []
    began = time.perf_counter()
    built = build_gallery(
        out, environments=["one_obstacle"], scenarios_dir=SCENARIOS, size=SIZE, animation="one_obstacle",
        gif_frames=4, gif_size=GIF_SIZE, log=lines.append, **TINY,
    )
    print(f"gallery of one environment in {time.perf_counter() - began:.2f} s:", *lines, sep="\n  ")
    return built


def test_the_gallery_writes_the_three_figures_the_gif_and_the_readme_under_stable_names(gallery: Gallery) -> None:
    names = sorted(p.name for p in gallery.out_dir.iterdir())
    assert names == sorted([
        "README.md", "one_obstacle-2d.png", "one_obstacle-3d.png", "one_obstacle-metrics.png",
        "one_obstacle-swarm.gif",
    ])
    assert sorted(p.name for p in gallery.files) == names


def test_the_2d_map_keeps_the_worlds_aspect_and_the_other_views_have_the_requested_size(gallery: Gallery) -> None:
    (entry,) = gallery.entries
    sizes = {view: Image.open(path).size for view, path in entry.images.items()}
    assert sizes == {"2d": (200, 200), "3d": SIZE, "metrics": SIZE}


def test_the_gif_has_one_frame_per_eased_iteration(gallery: Gallery) -> None:
    gif = Image.open(gallery.animation)
    assert gif.n_frames == gallery.animation_frames == len(eased_iterations(10, 4)) == 4
    assert gif.size == GIF_SIZE


def test_the_readme_row_holds_the_runs_own_numbers(gallery: Gallery) -> None:
    # The same run again, without any recorder: a run is a pure function of scenario and seed.
    scenario = psoviz.load_scenario(SCENARIOS / "one_obstacle.yaml").with_pso(**TINY)
    result = psoviz.plan(scenario, seed=0)
    text = gallery.readme.read_text()
    (row,) = {line for line in text.splitlines() if line.startswith("| One obstacle |")}
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert cells[1] == "13.87"  # the paper's length
    assert cells[3] == f"{result.path_length:.4f}"
    assert cells[4] == f"{result.optimal_length:.4f}" == "12.8159"
    if result.collision_free:
        assert cells[5] == f"{result.gap_percent:+.3f} %"
    assert cells[6] == ("yes" if result.collision_free else "NO")
    for image in ("one_obstacle-2d.png", "one_obstacle-3d.png", "one_obstacle-metrics.png", "one_obstacle-swarm.gif"):
        assert f"]({image})" in text
    assert "10 particles, 8 waypoints, 10 iterations" in text


def test_every_picture_is_small_enough_for_git(gallery: Gallery) -> None:
    for path in gallery.files:
        assert path.stat().st_size <= 300_000, path


# --- no viewer needed ---------------------------------------------------------------------


def test_the_paper_table_covers_the_four_shipped_environments() -> None:
    assert tuple(PAPER) == PAPER_SCENARIOS
    assert [PAPER[name].length for name in PAPER_SCENARIOS] == [12.73, 13.87, 15.06, 15.07]
    for name in PAPER_SCENARIOS:
        assert psoviz.load_scenario(SCENARIOS / f"{name}.yaml").name == name


def test_a_square_world_gets_a_square_map_inside_the_requested_size() -> None:
    assert map_size(10, 10, (1200, 800)) == (800, 800)
    assert map_size(10, 10, (400, 900)) == (400, 400)
    assert map_size(20, 10, (1200, 800))[0] == 1200  # wide worlds are limited by the width


def test_gif_frames_are_distinct_increasing_and_denser_at_the_start() -> None:
    steps = eased_iterations(300, 30)
    assert len(steps) == 30 and steps[0] == 0 and steps[-1] == 300
    assert all(a < b for a, b in zip(steps, steps[1:]))
    assert steps[15] < 150
    assert eased_iterations(3, 30) == [0, 1, 2, 3]


def test_a_png_over_budget_is_quantized_and_one_under_it_stays_lossless(tmp_path: Path) -> None:
    import numpy as np

    noisy = tmp_path / "noisy.png"
    Image.fromarray(np.random.default_rng(0).integers(0, 256, (200, 200, 3), dtype=np.uint8)).save(noisy)
    assert compress_png(noisy, max_bytes=60_000) == noisy.stat().st_size
    assert Image.open(noisy).mode == "P"
    flat = tmp_path / "flat.png"
    Image.new("RGB", (200, 200), (10, 20, 30)).save(flat)
    compress_png(flat, max_bytes=60_000)
    assert Image.open(flat).mode == "RGB"


def _entry(**changes) -> GalleryEntry:
    fields = dict(
        paper=PAPER["three_obstacles"], description="three cells", particles=100, waypoints=8, iterations=300,
        stop_reason="iteration limit", seed=0, path_length=12.8515, optimal_length=12.845,
        gap_percent=0.0506, collision_free=True, images={}, plan_seconds=0.4, render_seconds=2.5,
    )
    fields.update(changes)
    return GalleryEntry(**fields)


def test_a_colliding_path_has_no_gap_in_the_table() -> None:
    row = table_row(_entry(gap_percent=math.nan, collision_free=False))
    assert "n/a (collides)" in row and row.endswith("| NO |")
    assert "+17.322 %" in row  # the paper's 15.07 against the optimum 12.845


def test_a_readme_without_animation_says_nothing_of_a_gif(tmp_path: Path) -> None:
    text = readme_text(Gallery(tmp_path, (_entry(),), tmp_path / "README.md", None, 0, 0.0, 20.0))
    assert ".gif" not in text and "animation" not in text
    assert "| Three obstacles | 15.07 | +17.322 % | 12.8515 | 12.8450 | +0.051 % | yes |" in text


def test_an_unknown_environment_or_animation_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="environments"):
        build_gallery(tmp_path, environments=["five_obstacles"])
    with pytest.raises(InputError, match="animation"):
        build_gallery(tmp_path, environments=["one_obstacle"], animation="three_obstacles")


def test_the_gallery_command_is_listed_and_a_bad_size_exits_2(tmp_path: Path) -> None:
    runner = CliRunner()
    help_text = runner.invoke(main, ["gallery", "--help"])
    assert help_text.exit_code == 0 and "--no-gif" in help_text.output and "docs/figures" in help_text.output
    bad = runner.invoke(main, ["gallery", "--out", str(tmp_path), "--size", "big"])
    assert bad.exit_code == 2 and "--size" in bad.output
