"""``uavland render``: a video of landings from MuJoCo's offscreen renderer (issue 6)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")
pytest.importorskip("imageio_ffmpeg")

from uavland.cli import main  # noqa: E402
from uavland.cli.render_commands import write_video  # noqa: E402

pytestmark = pytest.mark.mujoco


def test_render_writes_a_video_in_which_the_vehicle_moves(tmp_path, capsys):
    import imageio.v3 as iio

    out = tmp_path / "landing.mp4"
    argv = [
        "render",
        "pd",
        "--out",
        str(out),
        "--episodes",
        "1",
        "--width",
        "96",
        "--height",
        "64",
        "--fps",
        "10",
    ]
    assert main.main(argv) == 0
    assert "1 landings, success 1.00" in capsys.readouterr().out
    frames = iio.imread(out)
    # 0.3 s held at the start, ~3 s of flight at 10 fps, 0.6 s held at the end.
    assert frames.shape[1:] == (64, 96, 3) and 25 <= len(frames) <= 60
    assert frames.std() > 5  # not a blank image
    # The chase camera follows the vehicle, so the scene around it moves from frame to frame.
    flying = frames[3:-6].astype(float)
    assert np.mean([np.abs(a - b).mean() for a, b in zip(flying[:-1], flying[1:], strict=True)]) > 0.5
    assert np.abs(frames[0].astype(float) - frames[-1]).mean() > 5


def test_gif_and_bad_names(tmp_path):
    from PIL import Image

    frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 120, 240)]
    path = write_video(frames, tmp_path / "a.gif", fps=10)
    with Image.open(path) as gif:
        assert gif.n_frames == 3
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        write_video(frames, tmp_path / "a.avi", fps=10)
    assert main.main(["render", "pd", "--out", str(tmp_path / "a.avi")]) == 2
