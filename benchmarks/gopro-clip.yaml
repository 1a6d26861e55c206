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
# The clip is split into both sides of every case, so what the adapters that learn learn from must
# come from elsewhere: the embedded generator's training traversal (another world, at 2 fps). A
# railway rendered in summer is far from a handheld street clip: the learned methods' numbers here
# say how they carry over, not how well they can do.
training:
  name: embedded-elsewhere
  dataset: embedded
  sources: {training: {video: training.mp4}}
  traversals: [training]
  fps: 2
protocols:
  alternate:
    kind: alternate_split
    traversal: clip
    fps: native
    step_frames: 90
    offsets: ["1/6", "1/3", "1/2", "2/3", "5/6"]
adapters: [sad, hog, bow, vlad, netvlad]
