name: gopro-clip
title: A real camera clip, alternate-frame split
description: >
  A 10.5 s handheld GoPro MAX clip (848x480, 29.97 fps, with audio and telemetry streams) split
  into database and query by alternate frames at its native rate (Garforth and Webb 2020): every
  source frame, a step of 90 source frames (3.003 s at 29.97 fps, their Bebop step), offsets 1/6
  to 5/6 of the step (15 to 75 frames). Too short for sequence matching; it shows the recipe on a
  real camera file.
dataset: gopro-clip
traversals:
  clip: {video: max-heromode.mp4}
ground_truth: {kind: frame_sync, tolerance_frames: 0}
protocols:
  alternate:
    kind: alternate_split
    traversal: clip
    fps: native
    step_frames: 90
    offsets: ["1/6", "1/3", "1/2", "2/3", "5/6"]
adapters: [sad, hog]
