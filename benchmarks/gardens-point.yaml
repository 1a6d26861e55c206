name: gardens-point
title: Gardens Point Walking, day against night and left against right
description: >
  One walk through QUT's Gardens Point campus recorded three times, 200 frames each (Glover 2014):
  by day on the left and on the right of the path, and at night on the right. The recordings are
  frame-synchronised, so the same index is the same place; images are converted to grey and
  resized to 64x32 as the frames rule does.
dataset: gardens-point
traversals:
  day_left: {images: day_left}
  day_right: {images: day_right}
  night_right: {images: night_right}
ground_truth: {kind: frame_sync, tolerance_frames: 2}
# what the adapters that learn learn from: the walk by day on the left side, a database only (never a query)
training: {name: day-left, traversals: [day_left]}
protocols:
  day-night:
    kind: season_pairs
    pairs: [[day_right, night_right]]
    ranked: true
  left-right:
    kind: season_pairs
    pairs: [[day_left, day_right]]
adapters: [seqslam, sad, hog, seq(sad), seq(hog), bow, bow-k10000, vlad, vlad-k16, netvlad, seq(netvlad),
           netvlad-triplet]
# pictures of a few correct and wrong matches of the day-night pair
examples: {adapters: [netvlad, hog], queries: 4}
