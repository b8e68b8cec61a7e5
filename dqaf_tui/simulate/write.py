"""Writing a simulated episode folder through the recorder imitation, optionally live.

Per frame, as xr_teleoperate does: render the camera images, write the JPEGs, then
append the frame's JSON (``recorder.RecorderWriter``). With ``image_every = k > 1``
only every k-th frame has images; the others record none, as for a camera frame that
was ``None`` (smaller folders, at the price of a 30/k fps camera). With ``realtime=True`` frame
``i`` is appended at ``t0 + i / fps`` (``t0`` = when the folder was created), so a
watcher sees the episode grow at the recording rate; the file is ended right after
the last frame.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.simulate.scenario import (
    EpisodeSpec,
    SimulatedEpisode,
    default_text,
    simulate_episode,
)

#: ``progress(i, n)`` is called after each frame is appended.
Progress = Callable[[int, int], None]


def write_episode(spec: EpisodeSpec, episode_dir: Path, realtime: bool = False,
                  progress: Progress | None = None,
                  sim: SimulatedEpisode | None = None) -> SimulatedEpisode:
    """Simulate ``spec`` (unless ``sim`` is given) and write it to ``episode_dir``.

    ``episode_dir`` must not exist yet or be empty of ``data.json``; it is created.
    Returns the simulated arrays, equal to what the folder reads back as.
    """
    episode_dir = Path(episode_dir)
    if (episode_dir / "data.json").exists():
        raise FileExistsError(f"{episode_dir} already holds a data.json")
    sim = sim if sim is not None else simulate_episode(spec)
    renderer = None
    if spec.images and spec.cameras:
        from dqaf_tui.simulate.render import Renderer

        renderer = Renderer(sim.scene, spec.cameras)
    writer = RecorderWriter(episode_dir, fps=spec.fps, text=spec.text or default_text(),
                            style=spec.style, keys=spec.keys, jpeg_quality=spec.jpeg_quality,
                            jpeg_optimize=spec.jpeg_optimize)
    writer.create()
    t0 = time.monotonic()
    n = sim.n_frames
    for i in range(n):
        if realtime:
            delay = t0 + i / spec.fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        state, action = sim.recorder_groups(i)
        images = renderer.frame(i) if renderer is not None and i % spec.image_every == 0 \
            else None
        writer.add(state, action, images)
        if progress is not None:
            progress(i + 1, n)
    writer.finish()
    return sim
