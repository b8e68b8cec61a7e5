"""Curation: the selected episodes of a recordings tree written as a training dataset.

- :mod:`.lerobot_layout`: the LeRobot v3.0 and v2.1 layouts (paths, ``info.json``,
  features) as LeRobot's own code writes them;
- :mod:`.lerobot_stats`: per-episode statistics as LeRobot computes them;
- :mod:`.lerobot_video`: camera streams encoded with PyAV, one frame per row;
- :mod:`.trim`: the rows an idle-end trim keeps;
- :mod:`.lerobot_writer`: episodes (arrays and frame sources) into a dataset folder;
- :mod:`.lerobot_export`: assessed records into kept and dropped episodes, the dataset
  and the manifest of what was kept, dropped and why;
- :mod:`.lerobot_schema`: checks a dataset folder against the documented layout.
"""
