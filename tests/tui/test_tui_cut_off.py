"""A take whose recording was cut off (the recorder stopped writing before it closed
``data.json``: ``aborted``) reads so in the queue and in the episode header, not as an
ordinary assessed take; a complete one does not."""

from __future__ import annotations

from tui_fakes import make_assessment

from dqaf_tui.episode import EpisodeState
from dqaf_tui.watch.queue_model import QueueRow
from dqaf_tui.widgets.queue_table import state_cell
from dqaf_tui.widgets.score_header import fitted_header


def test_the_queue_and_the_header_say_the_recording_is_cut_off() -> None:
    complete = make_assessment("episode_0009", score=8.1)
    cut = complete.model_copy(update={"episode": complete.episode.model_copy(
        update={"status": "aborted"})})
    for a, cell, badge in ((complete, "assessed", False), (cut, "✂ cut off", True)):
        row = QueueRow(key="episode_0009", state=EpisodeState.ASSESSED,
                       report=a.model_dump(mode="json"), assessment_id=1)
        assert str(state_cell(row, None)) == cell
        for width in (120, 80):
            header = fitted_header(width, "pick_can/episode_0009", a, "assessed", None,
                                   None)
            assert header.cell_len <= width
            words = header.plain
            assert ("recording cut off" in words or " cut " in words) == badge, words
